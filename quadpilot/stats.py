"""One-way ANOVA (in the layout of thesis Table 5.2) and Tukey HSD over groups of numbers."""

from __future__ import annotations

import numpy as np
from scipy import stats
from statsmodels.stats.multicomp import pairwise_tukeyhsd

ALPHA = 0.05
"""Significance level of the thesis (95 % confidence)."""


def one_way_anova(groups: dict[str, list[float]]) -> dict:
    """Degrees of freedom, sums of squares, mean squares (treatment, residual), F and p."""
    if len(groups) < 2 or any(len(v) < 2 for v in groups.values()):
        raise ValueError("ANOVA needs at least two groups of at least two values each")
    values = [np.asarray(v, float) for v in groups.values()]
    grand = np.concatenate(values).mean()
    ss_treat = float(sum(len(v) * (v.mean() - grand) ** 2 for v in values))
    ss_resid = float(sum(((v - v.mean()) ** 2).sum() for v in values))
    df = (len(values) - 1, sum(len(v) for v in values) - len(values))
    f, p = stats.f_oneway(*values)
    return {
        "df": df, "sum_sq": (ss_treat, ss_resid), "mean_sq": (ss_treat / df[0], ss_resid / df[1]),
        "F": float(f), "p": float(p), "significant": bool(p < ALPHA)
    }


def tukey_hsd(groups: dict[str, list[float]]) -> list[dict]:
    """Every pair: mean difference (second - first), its 95 % family-wise interval, adjusted p."""
    labels = np.concatenate([[k] * len(v) for k, v in groups.items()])
    values = np.concatenate([np.asarray(v, float) for v in groups.values()])
    res = pairwise_tukeyhsd(values, labels, alpha=ALPHA)
    rows = []
    for (i, j), diff, (lo, hi), p, reject in zip(
        ((i, j) for i in range(len(res.groupsunique)) for j in range(i + 1, len(res.groupsunique))),
        res.meandiffs, res.confint, res.pvalues, res.reject
    ):
        rows.append({"group1": str(res.groupsunique[i]), "group2": str(res.groupsunique[j]),
                     "meandiff": float(diff), "lower": float(lo), "upper": float(hi),
                     "p_adj": float(p), "reject": bool(reject)})
    return rows


def ci95_t(samples: np.ndarray, axis: int = 0) -> np.ndarray:
    """Half-width of the 95 % t confidence interval of the mean along `axis` (0 for one sample)."""
    n = samples.shape[axis]
    if n < 2:
        return np.zeros(np.delete(samples.shape, axis))
    return stats.t.ppf(0.975, n - 1) * samples.std(axis=axis, ddof=1) / np.sqrt(n)
