"""When the stroke model is unsure of a stroke's class, and which classes are then likely.

One rule for the whole product (the terminal, the JSON, the report, the class tables and the
correction's choice of reference): a stroke is uncertain when its top class probability is under
`UNCERTAIN_BELOW` or the second class is within `UNCERTAIN_MARGIN` of it. Both constants were set
with the correction (issue 18) before the development hold-out was measured, not tuned on it.
"""

from __future__ import annotations

from collections.abc import Iterable

UNCERTAIN_BELOW = 0.6
UNCERTAIN_MARGIN = 0.2


def ranked(probabilities: dict[str, float]) -> list[tuple[str, float]]:
    """(class, probability) pairs, likeliest first (ties by name, so the order is stable)."""
    return sorted(probabilities.items(), key=lambda kv: (-kv[1], kv[0]))


def is_uncertain(probabilities: dict[str, float]) -> bool:
    """The top class under `UNCERTAIN_BELOW`, or the second within `UNCERTAIN_MARGIN` of it."""
    order = ranked(probabilities)
    if not order:
        return True
    top = order[0][1]
    second = order[1][1] if len(order) > 1 else 0.0
    return top < UNCERTAIN_BELOW or top - second < UNCERTAIN_MARGIN


def likeliest(probabilities: dict[str, float], n: int = 2) -> list[tuple[str, float]]:
    """The `n` likeliest classes with their probabilities."""
    return ranked(probabilities)[:n]


def likely_classes(probabilities: dict[str, float], allowed: Iterable[str] | None = None,
                   max_classes: int = 3) -> list[str]:
    """The classes worth considering: the top one when sure; when uncertain, those within
    `UNCERTAIN_MARGIN` of the top (at least two, at most `max_classes`), among `allowed`."""
    keep = None if allowed is None else set(allowed)
    order = [name for name, _ in ranked(probabilities) if keep is None or name in keep]
    if len(order) < 2 or not is_uncertain({name: probabilities[name] for name in order}):
        return order[:1]
    top = probabilities[order[0]]
    near = [name for name in order if top - probabilities[name] <= UNCERTAIN_MARGIN]
    return (near if len(near) >= 2 else order[:2])[:max_classes]


def uncertain_text(probabilities: dict[str, float]) -> str:
    """'uncertain: b_slice 49 % or b_volley 35 %' (the two likeliest), for terminals and tables."""
    return "uncertain: " + " or ".join(f"{name} {p:.0%}" for name, p in likeliest(probabilities))
