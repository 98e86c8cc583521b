"""``decentral bench learning`` and ``decentral bench policy-speed``: their plumbing, small."""

from __future__ import annotations

import json

import pytest
from cli_helpers import run_cli as _cli

from decentral.errors import ConfigError
from decentral.learned.benchmarks import learning, policy_speed


def test_policy_speed_prints_each_path(monkeypatch, capsys):
    def once(call, number, repeat=7):  # each path called once: the plumbing, not the timing
        call()
        return 1e-6

    monkeypatch.setattr(policy_speed, "_best", once)
    code, out, err = _cli(monkeypatch, capsys, "bench", "policy-speed", "--batch", "1")
    assert code == 0, err
    figures = json.loads(out)
    assert set(figures["per_observation_us"]) == {"torch-1", "numpy-1"}  # batch 1: same names
    assert figures["batches_with_a_row_that_differs_from_it_alone"]["of"] == 200
    assert figures["batches_with_a_row_that_differs_from_it_alone"]["numpy-1 row by row"] == 0


def test_learning_shipped_evaluates_each_shipped_policy(monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(learning, "report", lambda label, controllers: seen.append(label))
    code, _, err = _cli(monkeypatch, capsys, "bench", "learning", "--shipped", "--algos", "sarl")
    assert code == 0, err
    assert seen == ["sarl"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("learning", "--algos", "dqn"), "--algos 'dqn'; accepted: sarl, marl-global"),
        (("policy-speed", "--batch", "0"), "--batch must be >= 1, got 0"),
    ],
)
def test_bad_input_is_one_line_exit_2(monkeypatch, capsys, args, message):
    code, _, err = _cli(monkeypatch, capsys, "bench", *args)
    assert code == 2 and err.count("\n") == 1 and message in err, err


def test_bench_train_quick_prints_each_method_with_its_shares_and_the_load(monkeypatch, capsys):
    code, out, err = _cli(monkeypatch, capsys, "bench", "train", "--quick", "--threads", "1",
                          "--num-envs", "64")  # fmt: skip
    assert code == 0, err
    rows = [line.split() for line in out.splitlines() if "env-steps/s" in line]
    assert [r[0] for r in rows] == ["sarl", "marl-global", "marl-partial"]
    assert all(float(r[1].replace(",", "")) > 0 for r in rows)
    assert all(w in out for w in ("simulation", "inference", "update", "load average"))
    assert "RECIPE CHANGE" in out  # --num-envs changes the recipe and says so
    code, _, err = _cli(monkeypatch, capsys, "bench", "train", "--algos", "dqn")
    assert code == 2 and "accepted: sarl" in err


def test_transfer_judges_every_shipped_seed_on_the_validation_set_and_keeps_them(
    monkeypatch, tmp_path
):
    from decentral.learned.benchmarks import transfer as bench
    from decentral.learned.policy import evaluate as evaluation
    from decentral.learned.policy.checkpoint import shipped_seeds

    calls = []

    def fake(controllers, condition="nominal", targets=None, simulator="kinematic", **_):
        calls.append(simulator)
        assert targets is None and condition == "nominal"  # the validation set, nominal
        return {"success_rate": 0.8 if simulator == "wheeled" else 1.0, "final_distance": {}}

    monkeypatch.setattr(evaluation, "evaluate", fake)
    out = tmp_path / "transfer.json"
    figures = bench.transfer(worlds="wheeled", workers=1, out=str(out))
    seeds = {a: shipped_seeds(a) for a in ("sarl", "marl-global", "marl-partial")}
    assert len(calls) == sum(map(len, seeds.values())) and set(calls) == {"wheeled"}
    for algo, shipped in seeds.items():
        wheeled = figures["methods"][algo]["wheeled"]
        assert wheeled["success_per_seed"] == [0.8] * len(shipped)
        assert wheeled["competent"] == 0 and abs(wheeled["mean"] - 0.8) < 1e-12
    calls.clear()
    assert bench.transfer(worlds="wheeled", workers=1, out=str(out)) == figures
    assert calls == []  # every evaluation was kept
    for kwargs, message in (({"worlds": "mars"}, "accepted: a comma-separated list"),
                            ({"family": "nope"}, "unknown family 'nope'"),
                            ({"workers": 0}, "--workers must be >= 1")):  # fmt: skip
        with pytest.raises(ConfigError, match=message):
            bench.transfer(out=str(out), **kwargs)
