"""``decentral bench mpc``: the MPC per-step timing table, at a tiny size."""

from __future__ import annotations

from cli_helpers import run_cli as _cli


def test_mpc_prints_a_row_per_mpc_and_solver(monkeypatch, capsys):
    args = ("bench", "mpc", "--duration", "0.1", "--solvers", "ipopt", "--mpcs", "centralized")
    code, out, err = _cli(monkeypatch, capsys, *args)
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("MPC per-step time, nominal, targets p1-p3, 0.1 s each")
    assert "step ms" in lines[1] and "worst final m" in lines[1]
    rows = [line for line in lines if line.startswith("centralized")]
    assert len(rows) == 1 and rows[0].split()[1] == "ipopt"


def test_an_unknown_mpc_is_one_line_exit_2(monkeypatch, capsys):
    code, _, err = _cli(monkeypatch, capsys, "bench", "mpc", "--mpcs", "centralized,bogus")
    assert code == 2 and err.count("\n") == 1
    assert "--mpcs 'bogus'; accepted: centralized, decentralized" in err
