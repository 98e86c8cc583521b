"""The paper's claims as data, checked against episode rows with interval estimates.

A :class:`Claim` is the paper's sentence, the condition it is about and the checks that
make it testable; each :class:`Check` compares an interval (:mod:`decentral.analysis.statistics`)
with a threshold: *supported* when the whole 95 % interval lies on the claimed side,
*contradicted* when it lies wholly on the other, *not resolved* when it straddles it (or
when a method has a single run: no interval over runs). Every interval is over runs (the
seed is the unit: each run aggregated over its episodes, then a whole-run bootstrap). A
claim is supported when every check is, contradicted when any check is, else not
resolved. Every sentence of the verdicts is computed from the rows; nothing is typed in.

"Consistently" is read as "in most episodes": a rate above one half. Under a fault,
"succeeds" means ending within 3 cm of the optimum (``gap_success``: gap to the optimum
<= 3 cm): the final distance <= 3 cm is impossible by construction where the optimum
itself is farther. In nominal, "reach the targets" is the final distance <= 3 cm
(``success``) in at least 90 % of episodes, the competence criterion.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from decentral.analysis.statistics import Estimate, Scores, improvement, rate, score_matrices
from decentral.episode.metrics import DEFAULT_SUCCESS_TOL

SUPPORTED, CONTRADICTED, OPEN = "supported", "contradicted", "not resolved"


@dataclasses.dataclass(frozen=True)
class Check:
    """``kind`` "rate_above"/"rate_below": the rate of the 0/1 ``metric`` of ``method``
    versus ``threshold`` (``gap_success``: the gap to the optimum <= 3 cm); "improves":
    P(``method`` has a lower gap than ``other``) > 1/2."""

    kind: str
    method: str
    metric: str = "gap_to_optimum"
    other: str = ""
    threshold: float = 0.5


@dataclasses.dataclass(frozen=True)
class Claim:
    text: str
    condition: str
    checks: tuple[Check, ...]


#: the paper's claims about its learned controllers, in its words
PAPER_CLAIMS = (
    Claim(
        "In nominal conditions, all three learned methods reach the targets.",
        "nominal",
        tuple(
            Check("rate_above", m, "success", threshold=0.9)
            for m in ("sarl", "marl-global", "marl-partial")
        ),
    ),
    Claim(
        "Under the disabled arm, MARL (global) consistently diverges.",
        "disabled_arm",
        (Check("rate_above", "marl-global", "diverged"),),
    ),
    Claim(
        "Under the disabled arm, SARL stays relatively stable (beside MARL global).",
        "disabled_arm",
        (
            Check("rate_below", "sarl", "diverged"),
            Check("improves", "sarl", other="marl-global"),
        ),
    ),
    Claim(
        "Under the disabled arm, MARL (partial) does best.",
        "disabled_arm",
        (
            Check("improves", "marl-partial", other="sarl"),
            Check("improves", "marl-partial", other="marl-global"),
        ),
    ),
    Claim(
        "Under the perturbed start, only MARL (partial) consistently succeeds.",
        "perturbed_start",
        (
            Check("rate_above", "marl-partial", "gap_success"),
            Check("rate_below", "sarl", "gap_success"),
            Check("rate_below", "marl-global", "gap_success"),
        ),
    ),
)


def _verdict(est: Estimate, threshold: float, above: bool, runs: int) -> str:
    if runs < 2:
        return OPEN + " (one run: no interval over runs)"
    if est.low > threshold:
        return SUPPORTED if above else CONTRADICTED
    if est.high < threshold:
        return CONTRADICTED if above else SUPPORTED
    return OPEN


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %"


def _interval(est: Estimate) -> str:
    return f"{_pct(est.value)} [{_pct(est.low)}, {_pct(est.high)}]"


def check_claim(
    claim: Claim, rows: Sequence[dict[str, Any]], suffix: str = "", reps: int = 1000
) -> dict[str, Any] | None:
    """The verdict of ``claim`` on ``rows`` (each method named ``method + suffix``, e.g.
    an ablation's ``-paper-reward``): ``{"claim", "verdict", "evidence": [sentences]}``,
    or None when a method or the condition is missing."""
    cond = [r for r in rows if r["condition"] == claim.condition]
    gaps = score_matrices(cond).get(claim.condition, {})
    evidence, verdicts = [], []
    for check in claim.checks:
        method, other = check.method + suffix, check.other + suffix if check.other else ""
        if method not in gaps or (other and other not in gaps):
            return None
        if check.kind == "improves":
            est = improvement(gaps[method], gaps[other], reps)
            runs = min(len(gaps[method].runs), len(gaps[other].runs))
            verdict = _verdict(est, 0.5, True, runs)
            evidence.append(
                f"P({method} has a lower gap than {other}) = {_interval(est)}: {verdict}"
            )
        else:
            scores: Scores
            if check.metric == "gap_success":  # a failed episode's gap is inf: no success
                gap = gaps[method]
                scores = dataclasses.replace(gap, values=(gap.values <= DEFAULT_SUCCESS_TOL) * 1.0)
            else:
                failed = 1.0 if check.metric == "diverged" else 0.0  # a crash never succeeds
                by = score_matrices(cond, check.metric, failed=failed)
                scores = by[claim.condition][method]
            est = rate(scores, reps)
            above = check.kind == "rate_above"
            verdict = _verdict(est, check.threshold, above, len(scores.runs))
            side = ">" if above else "<"
            what = "gap to the optimum <= 3 cm" if check.metric == "gap_success" else check.metric
            evidence.append(
                f"{method} {what} in {_interval(est)} of episodes "
                f"(runs: {len(scores.runs)}; claim: {side} {_pct(check.threshold)}): {verdict}"
            )
        verdicts.append(verdict.partition(" (")[0])
    overall = (
        CONTRADICTED
        if CONTRADICTED in verdicts
        else SUPPORTED
        if all(v == SUPPORTED for v in verdicts)
        else OPEN
    )
    return {"claim": claim.text, "verdict": overall, "evidence": evidence}


def claim_suffixes(methods: Sequence[str], claims: Sequence[Claim] = PAPER_CLAIMS) -> list[str]:
    """The suffixes ``s`` (``""`` first) for which every method the claims name, as
    ``method + s``, is among ``methods`` (e.g. ``"-paper-reward"`` for an ablation)."""
    named = {c.method for claim in claims for c in claim.checks} | {
        c.other for claim in claims for c in claim.checks if c.other
    }
    candidates = {""} | {m[len(n) :] for m in methods for n in named if m.startswith(n + "-")}
    have = set(methods)
    return sorted(s for s in candidates if all(n + s in have for n in named))


def check_claims(
    rows: Sequence[dict[str, Any]], claims: Sequence[Claim] = PAPER_CLAIMS, reps: int = 1000
) -> dict[str, list[dict[str, Any]]]:
    """``{suffix: [verdict, ...]}`` for every suffix :func:`claim_suffixes` finds."""
    from decentral.analysis.statistics import method_and_run

    methods = sorted({method_and_run(r["controller"])[0] for r in rows})
    out: dict[str, list[dict[str, Any]]] = {}
    for suffix in claim_suffixes(methods, claims):
        found = [check_claim(c, rows, suffix, reps) for c in claims]
        out[suffix] = [v for v in found if v is not None]
    return out


def missing_for_claims(
    rows: Sequence[dict[str, Any]], claims: Sequence[Claim] = PAPER_CLAIMS
) -> str:
    """One sentence naming exactly what ``rows`` lack for ``claims`` to be checked: the
    methods the claims name (as shipped, no suffix) with no row under a condition they are
    about, grouped by the conditions they lack (none named: all of them); "" if none lacks."""
    from decentral.analysis.statistics import method_and_run

    have = {(method_and_run(r["controller"])[0], r["condition"]) for r in rows}
    needed: dict[str, list[str]] = {}
    for claim in claims:
        for check in claim.checks:
            for method in filter(None, (check.method, check.other)):
                conditions = needed.setdefault(method, [])
                if claim.condition not in conditions:
                    conditions.append(claim.condition)
    groups: dict[tuple[str, ...], list[str]] = {}
    for method, conditions in sorted(needed.items()):
        lacking = [c for c in conditions if (method, c) not in have]
        if lacking:
            groups.setdefault(() if lacking == conditions else tuple(lacking), []).append(method)
    parts = [
        "no " + _listed(methods, "or") + (f" under {_listed(list(conds), 'or')}" if conds else "")
        for conds, methods in sorted(groups.items())
    ]
    if not parts:
        return ""
    return (
        f"The rows have {_listed(parts, 'and')}: the paper's claims that name them are not checked."
    )


def _listed(words: Sequence[str], last: str) -> str:
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} {last} {words[-1]}"
