"""The learning path: every tutorial opens with objectives, ends with a next link, is in
the path's table with its notebook, and converts to a valid ``.ipynb``."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

TUTORIALS = Path(__file__).resolve().parents[3] / "docs" / "tutorials"
PAGES = sorted(p for p in TUTORIALS.glob("*.md") if p.stem not in ("index", "solutions"))


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.stem)
def test_objectives_first_next_last(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    body = text.split("\n# ", 1)[1]
    first_section = body.split("\n## ", 1)[0]
    assert "**After this page you can**" in first_section
    assert "**Prerequisites:**" in first_section
    last = body.rsplit("\n## ", 1)[1]
    assert last.startswith("Next") and re.search(r"\]\([\w./]+\.md\)", last)


def test_index_lists_every_page_with_its_notebook() -> None:
    index = (TUTORIALS / "index.md").read_text(encoding="utf-8")
    for page in [*PAGES, TUTORIALS / "solutions.md"]:
        assert f"({page.stem}.md)" in index and f'href="{page.stem}.ipynb"' in index
        assert f"\n{page.stem}\n" in index  # in the toctree


@pytest.mark.parametrize("page", [*PAGES, TUTORIALS / "solutions.md"], ids=lambda p: p.stem)
def test_converts_to_a_valid_notebook(page: Path) -> None:
    nbformat = pytest.importorskip("nbformat")
    read = pytest.importorskip("myst_nb.core.read").read_myst_markdown_notebook
    nb = read(page.read_text(encoding="utf-8"))
    nb.metadata.pop("file_format", None)
    nbformat.validate(nb)
    assert sum(c.cell_type == "code" for c in nb.cells) >= 2


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.stem)
def test_exercises_with_checks(page: Path) -> None:
    from decentral.teaching import exercises

    text = page.read_text(encoding="utf-8")
    assert "\n## Exercises\n" in text
    section = text.split("\n## Exercises\n", 1)[1].split("\n## ", 1)[0]
    assert all(f"**{n}.**" in section for n in (1, 2, 3)) and "solutions.md" in section
    called = set(re.findall(r"ex\.(check_\w+)\(", section))
    assert called and all(hasattr(exercises, name) for name in called)
