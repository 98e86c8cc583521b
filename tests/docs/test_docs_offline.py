"""The docs read offline: MathJax served locally, and the build's check that no page loads a
script or stylesheet from the network (scripts/check_offline_html.py; no Sphinx build here)."""

from __future__ import annotations

import ast
import runpy
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CHECK = ROOT / "scripts" / "check_offline_html.py"


def _conf_value(name: str):
    tree = ast.parse((ROOT / "docs" / "conf.py").read_text())
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if any(isinstance(t, ast.Name) and t.id == name for t in targets):
            return ast.literal_eval(node.value)
    return None


def test_conf_serves_mathjax_from_the_site_and_the_build_checks_it():
    extensions = _conf_value("extensions")
    assert "sphinx-mathjax-offline" in extensions
    assert extensions.index("sphinx-mathjax-offline") > extensions.index("sphinx.ext.mathjax")
    assert _conf_value("mathjax_path") is None  # a CDN address here would win over the extension
    assert "sphinx-mathjax-offline" in (ROOT / "docs" / "requirements.txt").read_text()
    assert "check_offline_html.py" in (ROOT / "scripts" / "build_docs.sh").read_text()


def _site(tmp_path: Path, head: str, css: str = "body {}") -> Path:
    (tmp_path / "_static" / "mathjax").mkdir(parents=True)
    (tmp_path / "_static" / "mathjax" / "tex-chtml.js").write_text("")
    (tmp_path / "_static" / "theme.css").write_text(css)
    page = tmp_path / "sub" / "page.html"
    page.parent.mkdir()
    page.write_text(f"<html><head>{head}</head><body>\\(d(T)\\)</body></html>")
    return tmp_path


def test_a_local_site_passes(tmp_path):
    offences = runpy.run_path(str(CHECK))["offences"]
    head = (
        '<script defer src="../_static/mathjax/tex-chtml.js?v=1"></script>'
        '<link rel="stylesheet" href="../_static/theme.css">'
        '<link rel="next" href="https://example.org/next.html">'  # a link, not a fetch
        '<script src="data:text/javascript,1"></script>'
    )
    css = "a { background: url('data:image/svg+xml,<svg xmlns=\"http://www.w3.org/2000/svg\"/>') }"
    assert offences(_site(tmp_path, head, css)) == []


def test_a_cdn_script_a_remote_stylesheet_or_a_missing_asset_fails_in_one_line_each(tmp_path):
    head = (
        '<script defer src="https://cdn.example.org/mathjax@3/es5/tex-mml-chtml.js"></script>'
        '<link rel="stylesheet" href="//fonts.example.org/css">'
        '<script src="../_static/missing.js"></script>'
    )
    site = _site(tmp_path, head, css="@import 'https://fonts.example.org/x.css';")
    done = subprocess.run(
        [sys.executable, str(CHECK), str(site)], capture_output=True, text=True, check=False
    )
    assert done.returncode == 1
    assert done.stderr.splitlines() == [
        "check_offline_html: sub/page.html: loads "
        "https://cdn.example.org/mathjax@3/es5/tex-mml-chtml.js from the network",
        "check_offline_html: sub/page.html: loads //fonts.example.org/css from the network",
        "check_offline_html: sub/page.html: ../_static/missing.js is not in the site",
        "check_offline_html: _static/theme.css: loads https://fonts.example.org/x.css from "
        "the network",
    ]
