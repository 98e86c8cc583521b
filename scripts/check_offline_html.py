"""Check that a built HTML site loads no script, stylesheet or font from the network.

    python scripts/check_offline_html.py docs/_build/html

Every ``<script src>`` and ``<link rel="stylesheet"|"preload"|"icon" href>`` of every page
must be a local file that exists, and no CSS file may ``url()`` or ``@import`` an http(s)
address: offline, a CDN's MathJax leaves every formula as raw ``\\(d(T)\\)``. Prints one line
per offence and exits 1 if there is any (0 and a summary line if none).
"""

from __future__ import annotations

import re
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

#: <link rel=...> kinds the browser fetches to render the page
FETCHED_LINKS = {"stylesheet", "preload", "icon", "modulepreload"}
REMOTE = re.compile(r"^(?:https?:)?//", re.IGNORECASE)
CSS_REMOTE = re.compile(r"""(?:url\(\s*['"]?|@import\s+['"])((?:https?:)?//[^'")\s]+)""", re.I)


class _Assets(HTMLParser):
    """The addresses of the scripts and fetched links of one page."""

    def __init__(self) -> None:
        super().__init__()
        self.found: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        values = {k: v or "" for k, v in attrs}
        if tag == "script" and values.get("src"):
            self.found.append(values["src"])
        elif tag == "link" and values.get("href") and FETCHED_LINKS & _rel(values):
            self.found.append(values["href"])


def _rel(values: dict[str, str]) -> set[str]:
    return set(values.get("rel", "").lower().split())


def offences(site: Path) -> list[str]:
    """One line per remote or missing asset of the site under ``site``."""
    found = []
    for page in sorted(site.rglob("*.html")):
        parser = _Assets()
        parser.feed(page.read_text(encoding="utf-8", errors="replace"))
        for address in parser.found:
            where = page.relative_to(site)
            if REMOTE.match(address):
                found.append(f"{where}: loads {address} from the network")
                continue
            parts = urlsplit(address)
            if parts.scheme or not parts.path:  # data: URIs and the like
                continue
            if not (page.parent / unquote(parts.path)).is_file():
                found.append(f"{where}: {address} is not in the site")
    for sheet in sorted(site.rglob("*.css")):
        for address in CSS_REMOTE.findall(sheet.read_text(encoding="utf-8", errors="replace")):
            found.append(f"{sheet.relative_to(site)}: loads {address} from the network")
    return found


def main(argv: list[str]) -> int:
    if len(argv) != 1 or not Path(argv[0]).is_dir():
        print("usage: check_offline_html.py HTML_FOLDER (a built site)", file=sys.stderr)
        return 2
    site = Path(argv[0])
    found = offences(site)
    for line in found:
        print(f"check_offline_html: {line}", file=sys.stderr)
    if found:
        return 1
    pages = sum(1 for _ in site.rglob("*.html"))
    print(f"check_offline_html: {pages} pages load every script and stylesheet locally")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
