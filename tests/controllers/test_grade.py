"""``decentral grade``: the library's own decentralized pair and a deliberately bad
controller get different grades; a controller that peeks is refused in one line."""

from __future__ import annotations

import textwrap

import pytest

pytest.importorskip("typer")

from decentral.controllers import grade as gr

_MODULE = textwrap.dedent("""
    import numpy as np
    from decentral import Controller


    class Still(Controller):
        agents = ("base", "arm")
        observation_set = "local"

        def act(self, obs):
            return {"base": np.zeros(2), "arm": np.zeros(7)}


    class Peek(Still):
        def act(self, obs):
            obs["base"]["arm_q"]
            return super().act(obs)
""")


@pytest.fixture()
def students(tmp_path, monkeypatch):
    (tmp_path / "grade_students.py").write_text(_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)


def test_hidden_set_is_fixed_and_not_the_tutorials() -> None:
    from decentral.task.targets import TARGETS

    targets = gr.hidden_targets()
    assert targets == gr.hidden_targets()
    assert not set(targets.values()) & set(TARGETS.values())
    assert set(gr.CONDITIONS) - {"nominal", "disabled_arm"}


def test_library_pair_and_bad_controller_grade_differently(students) -> None:
    good, bad = gr.grade("ikpi-decentralized"), gr.grade("grade_students:Still")
    assert good.refused is None and bad.refused is None
    assert good.letter == "A" and bad.letter == "F" and good.score > bad.score
    assert all(bad.gaps["grade_students:Still"][c] > 0.1 for c in gr.CONDITIONS)


def test_peeking_controller_is_refused_in_one_line(students) -> None:
    import typer
    from typer.testing import CliRunner

    app = typer.Typer()
    gr.register(app)
    app.command("noop")(lambda: None)  # a second command, so "grade" is a subcommand
    done = CliRunner().invoke(app, ["grade", "grade_students:Peek"])
    assert done.exit_code == 1
    lines = done.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("refused:")
    assert "ObservationError" in lines[0] and "arm_q" in lines[0]
