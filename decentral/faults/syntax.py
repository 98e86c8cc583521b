"""The written form of a condition: terms joined by ``+``, each with an optional severity
and an optional window in time.

::

    CONDITION := TERM ( "+" TERM )*
    TERM      := NAME [ "(" NUMBER ")" ] [ "@" ONSET [ "-" END ] ]

* ``NAME`` -- a condition name (built in, registered, an entry point or ``module:NAME``);
* ``(NUMBER)`` -- the severity of a parameterised family (:class:`Family`), e.g.
  ``weak_arm(0.5)``, ``lagging_arm(0.6)``;
* ``@ONSET`` -- the term's faults act from ``ONSET`` s on (``disabled_base@5``);
* ``@ONSET-END`` -- they act inside ``[ONSET, END)`` s only (``disabled_base@1-4``).

Spaces are allowed around the parts. This module only reads the text
(:func:`parse_term`, :func:`split_terms`); :mod:`decentral.faults.conditions` builds the faults.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from decentral.errors import ConfigError

#: what a term may look like, for the errors
FORMS = "NAME, NAME(SEVERITY), NAME@ONSET or NAME@ONSET-END (seconds), e.g. weak_arm(0.5)@3"

_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_TIME = r"(?:\d+\.?\d*|\.\d+)"
_TERM = re.compile(
    r"^(?P<name>[A-Za-z_][\w.]*(?::[A-Za-z_][\w.]*)?)\s*"
    r"(?:\(\s*(?P<param>[^()]*?)\s*\))?\s*"
    r"(?:@\s*(?P<start>[^-]*?)\s*(?:-\s*(?P<end>.*?)\s*)?)?$"
)


@dataclass(frozen=True)
class Family:
    """A condition with one severity parameter: ``NAME(value)`` builds ``build(value)``;
    the bare ``NAME`` is ``NAME(default)``."""

    parameter: str  # what the number is, with its unit
    low: float
    high: float
    default: float
    build: Callable[[Any], tuple]
    integer: bool = False

    def check(self, value: float, term: str) -> float | int:
        """``value`` if accepted, else a one-line error naming the range."""
        kind = "an integer" if self.integer else "a number"
        accepted = f"{kind} {self.low:g} <= {self.parameter} <= {self.high:g}"
        if self.integer and value != int(value):
            raise ConfigError(f"condition {term!r}: {value:g} is no integer; accepted: {accepted}")
        if not self.low <= value <= self.high:
            raise ConfigError(f"condition {term!r}: {value:g} out of range; accepted: {accepted}")
        return int(value) if self.integer else value


@dataclass(frozen=True)
class Term:
    """One ``+``-separated part of a condition name, as written."""

    name: str
    param: float | None = None
    start: float = 0.0
    end: float = math.inf

    @property
    def timed(self) -> bool:
        """Whether the term has a window other than the whole episode."""
        return self.start > 0.0 or self.end != math.inf


def split_terms(text: str) -> list[str]:
    """``text`` split at the ``+`` outside parentheses (``a(+1)+b`` is two terms)."""
    parts, depth, current = [], 0, ""
    for char in text:
        depth += {"(": 1, ")": -1}.get(char, 0)
        if char == "+" and depth == 0:
            parts.append(current.strip())
            current = ""
        else:
            current += char
    return [*parts, current.strip()]


def _number(text: str, pattern: str, what: str, term: str) -> float:
    if not re.fullmatch(pattern, text or ""):
        raise ConfigError(f"condition {term!r}: {what} {text!r} is not a number; accepted: {FORMS}")
    value = float(text)
    if not math.isfinite(value):
        raise ConfigError(f"condition {term!r}: {what} {text!r} is not finite; accepted: {FORMS}")
    return value


def parse_term(term: str) -> Term:
    """The parts of one term, or a one-line :class:`ConfigError` saying what was wrong."""
    match = _TERM.match(term)
    if not term or match is None:
        raise ConfigError(f"condition {term!r} is malformed; accepted: {FORMS}")
    param = match["param"]
    value = None if param is None else _number(param, _NUMBER, "severity", term)
    if match["start"] is None:
        return Term(match["name"], value)
    start = _number(match["start"], _TIME, "onset", term)
    end = math.inf if match["end"] is None else _number(match["end"], _TIME, "end", term)
    if not end > start:
        raise ConfigError(
            f"condition {term!r}: the window [{start:g}, {end:g}) s is empty; accepted: "
            "NAME@ONSET-END with ONSET < END"
        )
    return Term(match["name"], value, start, end)


def generic(term: Term) -> str:
    """``term`` with its severity replaced by a dot: the family a fragility
    curve groups (``weak_arm(0.5)@3`` -> ``weak_arm(·)@3``)."""
    window = ""
    if term.timed:
        window = f"@{term.start:g}" + ("" if term.end == math.inf else f"-{term.end:g}")
    return f"{term.name}(·){window}"


def severity(name: str, families: Mapping[str, Family]) -> tuple[str, str, float] | None:
    """``(family, parameter, value)`` of a condition name with exactly one term of
    ``families`` (:data:`decentral.faults.conditions.FAMILIES`), else None: what a fragility curve
    groups by. ``weak_arm(0.5)@3`` gives ``("weak_arm(·)@3", "the arm's command scale",
    0.5)``; a bare family name counts at its default (``weak_arm`` at 0.3)."""
    try:
        parts = [(text, parse_term(text)) for text in split_terms(str(name))]
    except ConfigError:
        return None
    found = [i for i, (_, term) in enumerate(parts) if term.name in families]
    if len(found) != 1:
        return None
    term = parts[found[0]][1]
    family = families[term.name]
    texts = [generic(t) if j == found[0] else text for j, (text, t) in enumerate(parts)]
    value = family.default if term.param is None else term.param
    return "+".join(texts), family.parameter, float(value)


__all__ = ["FORMS", "Family", "Term", "generic", "parse_term", "severity", "split_terms"]
