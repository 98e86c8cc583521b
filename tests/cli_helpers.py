"""Running the ``decentral`` command inside the test process."""

import sys

from decentral.cli import main


def run_cli(monkeypatch, capsys, *args: str) -> tuple[int, str, str]:
    """``decentral ARGS...`` in this process: ``(exit code, stdout, stderr)``."""
    monkeypatch.setattr(sys, "argv", ["decentral", *args])
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = exc.code or 0
    out = capsys.readouterr()
    return code, out.out, out.err
