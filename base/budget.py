"""The memory budget of the readers: sizes a file declares are checked against it before
anything is allocated, so no small file can cost gigabytes.

One setting, `QUADPILOT_MEMORY_BUDGET_MB` (default 256), bounds what one file may make us
allocate: the declared sizes of a checkpoint's zip members (in all), an actor's parameters,
and the constants an ONNX graph holds and folds (in all; one tensor at most the budget in
float32 elements; a tensor computed from the input at most budget / 256 elements per sample,
1 Mi at the default). Raise it for a bigger model.
"""

from __future__ import annotations

import os

BUDGET_VARIABLE = "QUADPILOT_MEMORY_BUDGET_MB"
DEFAULT_BUDGET_MB = 256
MB = 1 << 20


class BudgetError(ValueError):
    """A file declares more than the memory budget allows; nothing was allocated for it."""


def budget_bytes() -> int:
    raw = os.environ.get(BUDGET_VARIABLE, "")
    if not raw:
        return DEFAULT_BUDGET_MB * MB
    try:
        value = int(raw)
    except ValueError:
        value = 0
    if value < 1:
        raise BudgetError(f"{BUDGET_VARIABLE} must be a positive number of MB, got {raw!r}")
    return value * MB


def check_bytes(what: str, nbytes: int, budget: int | None = None) -> None:
    """Refuse `what` if it would take more than the budget (one line, says how to raise it)."""
    budget = budget_bytes() if budget is None else budget
    if nbytes > budget:
        raise BudgetError(f"{what} would take {nbytes / MB:.1f} MB, over the memory budget of "
                          f"{budget / MB:.0f} MB (set {BUDGET_VARIABLE} to raise it)")


def elements_limit(budget: int | None = None) -> int:
    """Elements one folded constant may hold: the budget in float32."""
    return (budget_bytes() if budget is None else budget) // 4


def activation_limit(budget: int | None = None) -> int:
    """Elements one computed tensor may hold per sample (1 Mi at the default budget)."""
    return (budget_bytes() if budget is None else budget) // 256


def check_elements(what: str, n: int, limit: int) -> None:
    if n > limit:
        raise BudgetError(f"{what} would hold {n} elements, over the {limit} the memory budget "
                          f"allows (set {BUDGET_VARIABLE} to raise it)")
