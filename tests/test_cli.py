import json
import sys

import pytest

from decentral.cli import main


def _cli(monkeypatch, capsys, *args):
    monkeypatch.setattr(sys, "argv", ["decentral", *args])
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    return code, out.out, out.err


def test_list_shows_controllers_conditions_and_scenarios(monkeypatch, capsys):
    code, out, _ = _cli(monkeypatch, capsys, "list")
    assert code == 0
    for word in ("ikpi-centralized", "perturbed_start", "local", "paper"):
        assert word in out


def test_run_writes_trace_result_and_plot(monkeypatch, capsys, tmp_path):
    code, out, _ = _cli(
        monkeypatch,
        capsys,
        "run",
        "--controller",
        "ikpi-decentralized",
        "--condition",
        "disabled_arm",
        "--target",
        "0.4,-0.6,0.5",
        "--duration",
        "3",
        "--out",
        str(tmp_path / "r"),
    )
    assert code == 0 and "gap_to_optimum" in out
    result = json.loads((tmp_path / "r" / "result.json").read_text())
    assert result["condition"] == "disabled_arm" and "versions" in result["provenance"]
    header = (tmp_path / "r" / "trace.csv").read_text().splitlines()[0].split(",")
    assert {"time", "distance", "ee_x", "base_yaw", "q7", "cmd_base_0"} <= set(header)
    assert (tmp_path / "r" / "distance.png").stat().st_size > 1000


def test_sweep_prints_a_summary_and_resumes(monkeypatch, capsys, tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text('name = "s"\ntargets = ["p1"]\nconditions = ["nominal"]\nduration = 1.0\n')
    args = (
        "sweep",
        str(scenario),
        "--controllers",
        "ikpi-centralized,ikpi-decentralized",
        "--out",
        str(tmp_path / "res"),
    )
    code, out, _ = _cli(monkeypatch, capsys, *args)
    assert code == 0 and "ikpi-decentralized" in out and "summary" in out
    assert len(list((tmp_path / "res" / "episodes").glob("*.json"))) == 2


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("run", "--controller", "nope"), "unknown controller 'nope'"),
        (("run", "-c", "ikpi-centralized", "--target", "p7"), "unknown target 'p7'"),
        (("run", "-c", "ikpi-centralized", "--target", "1,2,inf"), "not finite"),
        (("run", "-c", "ikpi-centralized", "--condition", "x"), "unknown condition 'x'"),
        (("run", "-c", "ikpi-centralized", "--duration", "-1"), "--duration must be"),
        (("sweep", "nope"), "unknown scenario 'nope'"),
        (("sweep", "quick", "--workers", "0"), "--workers must be >= 1"),
        (("run", "-c", "ikpi-centralized", "--out", "/proc/forbidden"), "not writable"),
        (("export", "sdf", "x.sdf"), "unknown export kind"),
        (("train", "dqn"), "unknown algorithm 'dqn'"),
        (("bench", "paper", "--reps", "0"), "--reps must be >= 1"),
    ],
)
def test_bad_input_is_one_line_on_stderr_with_exit_code_2(monkeypatch, capsys, args, message):
    code, _, err = _cli(monkeypatch, capsys, *args)
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_a_failed_episode_exits_1_with_its_reason(monkeypatch, capsys):
    code, out, _ = _cli(monkeypatch, capsys, "run", "-c", "plugins:ReturnsNaN", "--duration", "1")
    assert code == 1 and "non-finite" in out


def test_every_command_has_help(monkeypatch, capsys):
    commands = ["list", "run", "sweep", "report", "bench", "export", "train"]
    subcommands = [("bench", name) for name in ("paper", "loop", "ikpi", "workers")]
    for command in [(c,) for c in commands] + subcommands:
        code, out, _ = _cli(monkeypatch, capsys, *command, "--help")
        assert code == 0 and "Usage" in out
