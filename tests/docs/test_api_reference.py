"""The API reference: the page lists every room and plug-in, Sphinx is set up to render the
docstrings (Google style) and check their cross-references, and the functions a user calls
or a plug-in overrides document their arguments (no Sphinx build here)."""

from __future__ import annotations

import ast
import glob
import inspect
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "api.md"

ROOMS = [
    "decentral.robot",
    "decentral.control",
    "decentral.task",
    "decentral.faults",
    "decentral.episode",
    "decentral.simulators",
    "decentral.experiments",
    "decentral.analysis",
]
PLUGINS = [
    "decentral.controllers",
    "decentral.learned.model",
    "decentral.learned.algorithms",
    "decentral.learned.policy",
    "decentral.studies.observability",
]


def _conf_value(name: str):
    tree = ast.parse((ROOT / "docs" / "conf.py").read_text())
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if any(isinstance(t, ast.Name) and t.id == name for t in targets):
            return ast.literal_eval(node.value)
    return None


def _autosummary_entries(text: str) -> list[str]:
    """The modules of the page's autosummary tables (docs/conf.py writes a page for each,
    and for every submodule of a package among them)."""
    names = []
    for block in re.findall(r"\.\. autosummary::\n((?:   .*\n|\n)*)", text):
        names += [ln.strip() for ln in block.splitlines() if ln.strip().startswith("decentral")]
    return names


def test_the_page_is_in_the_site_and_lists_every_room_and_plugin():
    index = (ROOT / "docs" / "index.md").read_text()
    assert re.search(r"^api$", index, flags=re.M), "docs/index.md's toctree must list api"
    text = PAGE.read_text()
    entries = _autosummary_entries(text)
    for name in ROOMS + PLUGINS:
        assert name in entries, f"docs/api.md does not document {name}"
    assert "api/toplevel.txt" in text  # decentral.__all__, written by docs/conf.py


def test_sphinx_renders_google_docstrings_and_checks_references():
    extensions = _conf_value("extensions")
    for ext in ("sphinx.ext.autodoc", "sphinx.ext.autosummary", "sphinx.ext.napoleon"):
        assert ext in extensions
    assert _conf_value("nitpicky") is True
    assert _conf_value("napoleon_google_docstring") is True
    conf = (ROOT / "docs" / "conf.py").read_text()
    assert "_write_api_pages()" in conf  # one page per module, submodules included


@pytest.mark.parametrize(
    "path",
    [
        "decentral.api:run",
        "decentral.api:sweep",
        "decentral.api:plan_sweep",
        "decentral.episode.runner:run_episode",
        "decentral.episode.metrics:summarize",
        "decentral.experiments.scenario:load_scenario",
        "decentral.faults.conditions:get_condition",
        "decentral.control.interface:Controller.act",
        "decentral.control.interface:Controller.reset",
        "decentral.control.interface:Team",
        "decentral.episode.world:World",
        "decentral.episode.world:World.step",
        "decentral.faults.base:Fault.initial_state",
        "decentral.faults.base:Fault.filter_commands",
        "decentral.faults.base:Fault.observe",
        "decentral.simulators.base:Simulator.reset",
        "decentral.simulators.base:Simulator.step",
    ],
)
def test_what_a_user_calls_or_overrides_documents_its_arguments(path):
    import importlib

    module, _, attr = path.partition(":")
    obj = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    doc = inspect.getdoc(obj) or ""
    assert "Args:" in doc, f"{path}: no Args section"


HISTORY = re.compile(r"\b(former|formerly|used to)\b", re.I)


def test_module_and_class_docstrings_say_what_is_not_what_was():
    offences = []
    for folder in ("decentral", "controllers", "learned", "studies"):
        for file in sorted(glob.glob(str(ROOT / folder / "**" / "*.py"), recursive=True)):
            tree = ast.parse(Path(file).read_text(encoding="utf-8"))
            nodes = [tree, *(n for n in ast.walk(tree) if isinstance(n, ast.ClassDef))]
            for node in nodes:
                doc = re.sub(r"``.*?``", "", ast.get_docstring(node) or "", flags=re.S)
                if HISTORY.search(doc):
                    offences.append(f"{Path(file).relative_to(ROOT)}:{getattr(node, 'name', '')}")
    assert not offences, f"history in docstrings (it belongs in git): {offences}"


def test_the_architecture_page_names_the_rooms_and_where_to_add_each_thing():
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    for room in ("robot", "control", "task", "faults", "simulators", "episode", "experiments"):
        assert f"{room}/" in text, f"docs/architecture.md does not name decentral/{room}/"
    assert "## Which room imports which" in text
    table = text.split("## Where to add", 1)[1].split("\n## ", 1)[0]
    for thing in (
        "a **fault**",
        "a **controller family**",
        "an **observation set**",
        "a **metric**",
        "a **simulator backend**",
        "a **backend for jobs**",
        "a **shipped result**",
        "a **CLI command**",
        "a **benchmark**",
    ):
        assert thing in table, f"docs/architecture.md's table has no row for {thing}"
