"""The MPC page types no command limit: it is executed, and its limits come from the code."""

from __future__ import annotations

import re
from pathlib import Path

PAGE = Path(__file__).resolve().parents[2] / "docs" / "mpc.md"


def test_mpc_page_reads_its_limits_from_the_code() -> None:
    text = PAGE.read_text(encoding="utf-8")
    assert text.startswith("---\nfile_format: mystnb")  # executed when the docs build
    cells = re.findall(r"```\{code-cell\}.*?```", text, flags=re.S)
    assert any("LIMITS" in c and "whole_body_problem" in c for c in cells)
    prose = re.sub(r"```\{code-cell\}.*?```", "", text, flags=re.S)
    typed = re.findall(r"\d\s*(?:m/s²|rad/s²|Hz)|\d\s*m/s per side", prose)
    assert not typed, f"limits typed into docs/mpc.md: {typed}"
