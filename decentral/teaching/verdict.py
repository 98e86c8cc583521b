"""The answer of an exercise check, and the helpers every check compares numbers with."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Verdict", "close", "compare_choices", "hinted", "number"]


@dataclass(frozen=True)
class Verdict:
    """``ok`` says right or wrong; ``why`` explains without giving the answer away."""

    ok: bool
    why: str

    def __bool__(self) -> bool:
        return self.ok

    def __str__(self) -> str:
        return ("right: " if self.ok else "not yet: ") + self.why


def close(value: float, truth: float, rel: float = 1e-3) -> bool:
    """``value`` within ``rel`` of ``truth`` (relative above 1, absolute below)."""
    return bool(np.isfinite(value) and abs(value - truth) <= rel * max(1.0, abs(truth)))


def number(value: Any) -> float:
    """``value`` as a float; NaN when it is not a number."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def hinted(
    value: float, truth: float, wrong: Mapping[str, float], default: str, rel: float = 1e-3
) -> Verdict:
    """Right if ``value`` is ``truth`` (within ``rel``, see :func:`close`); else the hint of
    the known mistake it matches."""
    if close(value, truth, rel):
        return Verdict(True, "that is the value")
    for why, other in wrong.items():
        if close(value, other, rel):
            return Verdict(False, why)
    return Verdict(False, default)


def compare_choices(
    chosen: set[Any],
    truth: set[Any],
    right: str,
    why_extra: Callable[[Any], str],
    why_missing: Callable[[int], str],
    key: Callable[[Any], Any] | None = None,
) -> Verdict:
    """Right if ``chosen`` is ``truth``; else why the first wrong choice (in ``key`` order)
    is wrong, or, if none is, a hint given how many right choices are still missing."""
    if chosen == truth:
        return Verdict(True, right)
    extra = sorted(chosen - truth, key=key)
    if extra:
        return Verdict(False, why_extra(extra[0]))
    return Verdict(False, why_missing(len(truth - chosen)))
