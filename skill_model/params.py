"""Trainable-parameter counts and the equal-budget choice of m (section 5.1.1, 5.1.3)."""

from __future__ import annotations

from collections.abc import Mapping

from skill_model.features import WRENCH_DIM

#: Section 5.1.3 / Fig. 5.4: k = 1 and k = 2 needed larger models (50·10³ and 30·10³) to converge.
THESIS_BUDGET_EXCEPTIONS: dict[int, int] = {1: 50_000, 2: 30_000}


def count_parameters(cell: str, head: str, n_inputs: int, units: int, k: int, c: int = WRENCH_DIM) -> int:
    """Number of trainable parameters of :class:`skill_model.model.SkillModel` for these hyperparameters.

    torch's LSTM/GRU keep two bias vectors per gate (``b_ih``, ``b_hh``), so an LSTM layer holds
    ``4m(n_inputs + m) + 8m``; the MDN head is a biased linear map from ``[h, c]`` (2m) to ``k(c + 2)``.
    """
    m = units
    if cell == "lstm":
        encoder, width = 4 * m * (n_inputs + m) + 8 * m, 2 * m
    elif cell == "gru":
        encoder, width = 3 * m * (n_inputs + m) + 6 * m, m
    elif cell == "mlp":
        encoder, width = m * n_inputs + m, m
    else:
        raise ValueError(f"cell must be 'lstm', 'gru' or 'mlp'; got {cell!r}")
    if head == "mdn":
        out = k * (c + 2)
    elif head == "mse":
        out = c
    else:
        raise ValueError(f"head must be 'mdn' or 'mse'; got {head!r}")
    return encoder + (width + 1) * out


def units_for_budget(budget: int, cell: str, head: str, k: int, n_inputs: int, max_units: int = 4096) -> int:
    """The m whose parameter count is closest to ``budget`` (ties go to the smaller m).

    With integer m the count moves in steps of roughly ``8m`` for the LSTM, so the result is within about
    ±2 % of a 15·10³ budget rather than the thesis' ±1 %.
    """
    if budget < count_parameters(cell, head, n_inputs, 1, k):
        raise ValueError(f"a budget of {budget} parameters is below the smallest model (m = 1) for k = {k}")
    best, best_err = 1, abs(count_parameters(cell, head, n_inputs, 1, k) - budget)
    for m in range(2, max_units + 1):
        err = abs(count_parameters(cell, head, n_inputs, m, k) - budget)
        if err < best_err:
            best, best_err = m, err
        elif count_parameters(cell, head, n_inputs, m, k) > budget:
            break
    return best


def budget_for_k(k: int, default: int = 15_000, exceptions: Mapping[int, int] | None = None) -> int:
    """Parameter budget for a model with ``k`` kernels: ``default`` unless ``exceptions`` names ``k``.

    Pass :data:`THESIS_BUDGET_EXCEPTIONS` to reproduce Fig. 5.4, ``{}`` for a strictly equal budget.
    """
    table = THESIS_BUDGET_EXCEPTIONS if exceptions is None else exceptions
    return int(table.get(int(k), default))
