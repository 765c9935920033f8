"""Within-subject tests for three (or more) conditions, as pure functions.

Per metric: the Friedman test with Kendall's W, then pairwise Wilcoxon
signed-rank tests with Holm's correction and the rank-biserial correlation.
p-values are exact (complete enumeration of the within-subject permutations)
whenever that is feasible, which it is for any pilot-sized study; the
asymptotic chi-square p of the Friedman test is reported alongside.

With n participants, the smallest two-sided p a Wilcoxon signed-rank test can
give is 2 / 2**n, so after Holm over m pairs no pair can go below
``m * 2 / 2**n``: :func:`min_holm_p`. For m = 3 that is above 0.05 for n < 7.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pingouin as pg
from scipy import stats

__all__ = [
    "EXACT_LIMIT",
    "FriedmanResult",
    "WilcoxonResult",
    "friedman",
    "min_holm_p",
    "min_wilcoxon_p",
    "pairwise_wilcoxon",
    "within_subject_tests",
]

EXACT_LIMIT = 300_000
"""Largest number of permutations enumerated exactly; above it, Monte Carlo."""
_MONTE_CARLO = 100_000


@dataclass(frozen=True, slots=True)
class FriedmanResult:
    """Friedman test of one metric across conditions.

    Attributes
    ----------
    metric : str
    n : int
        Participants with a value in every condition (complete cases).
    k : int
        Number of conditions.
    statistic : float
        Friedman chi-square Q (tie-corrected), NaN when nothing varies.
    df : int
        k - 1.
    p_asymptotic : float
        From the chi-square distribution with k - 1 degrees of freedom.
    p_exact : float
        Permutation p over all (k!)**n within-subject relabellings (or a
        Monte Carlo estimate, see ``p_method``).
    p_method : str
        ``"exact"`` or ``"monte-carlo"``.
    kendall_w : float
        Kendall's coefficient of concordance, Q / (n (k - 1)), 0..1.
    """

    metric: str
    n: int
    k: int
    statistic: float
    df: int
    p_asymptotic: float
    p_exact: float
    p_method: str
    kendall_w: float


@dataclass(frozen=True, slots=True)
class WilcoxonResult:
    """Wilcoxon signed-rank test of one pair of conditions.

    Attributes
    ----------
    metric, a, b : str
        The metric and the two conditions; differences are a - b.
    n : int
        Complete pairs.
    n_nonzero : int
        Pairs with a non-zero difference (zeros are dropped, Wilcoxon's method).
    statistic : float
        W, the smaller of the positive and negative rank sums.
    p_exact : float
        Two-sided permutation p over the 2**n_nonzero sign flips.
    p_holm : float
        ``p_exact`` after Holm's correction over the pairs of this metric.
    p_method : str
        ``"exact"`` or ``"monte-carlo"``.
    rank_biserial : float
        Matched-pairs rank-biserial correlation, -1..1, positive when a > b.
    median_difference : float
        Median of a - b.
    """

    metric: str
    a: str
    b: str
    n: int
    n_nonzero: int
    statistic: float
    p_exact: float
    p_holm: float
    p_method: str
    rank_biserial: float
    median_difference: float


def min_wilcoxon_p(n: int) -> float:
    """Smallest two-sided exact p of a Wilcoxon signed-rank test on n pairs: 2 / 2**n."""
    if n < 1:
        return 1.0
    return min(1.0, 2.0 / 2.0**n)


def min_holm_p(n: int, n_pairs: int = 3) -> float:
    """Smallest Holm-adjusted p any of ``n_pairs`` Wilcoxon tests on n pairs can reach.

    Holm multiplies the smallest p by ``n_pairs``: ``n_pairs * 2 / 2**n``
    (0.09375 for n = 6 and three pairs; 0.046875 for n = 7).
    """
    return min(1.0, n_pairs * min_wilcoxon_p(n))


def _complete(wide: pd.DataFrame) -> pd.DataFrame:
    return wide.dropna(axis=0, how="any")


def friedman(wide: pd.DataFrame, metric: str = "") -> FriedmanResult:
    """Friedman test with Kendall's W on a participants x conditions table.

    Parameters
    ----------
    wide : DataFrame, shape (participants, conditions)
        One value per participant (row) and condition (column); rows with a
        missing value are dropped.
    metric : str
        Name carried into the result.
    """
    data = _complete(wide).to_numpy(dtype=float)
    n, k = data.shape
    nan = float("nan")
    if n < 2 or k < 3 or np.all(data == data[:, :1]):
        return FriedmanResult(metric, n, k, nan, k - 1, nan, nan, "none", nan)
    samples = tuple(data.T)
    chi2 = stats.friedmanchisquare(*samples)
    permutations = math.factorial(k) ** n
    exact = permutations <= EXACT_LIMIT

    def statistic(*s: np.ndarray, axis: int = -1) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.nan_to_num(stats.friedmanchisquare(*s, axis=axis).statistic, nan=0.0)

    perm = stats.permutation_test(
        samples,
        statistic,
        permutation_type="samples",
        vectorized=True,
        n_resamples=np.inf if exact else _MONTE_CARLO,
        alternative="greater",
        rng=np.random.default_rng(0),
    )
    q = float(chi2.statistic)
    return FriedmanResult(
        metric=metric,
        n=n,
        k=k,
        statistic=q,
        df=k - 1,
        p_asymptotic=float(chi2.pvalue),
        p_exact=float(perm.pvalue),
        p_method="exact" if exact else "monte-carlo",
        kendall_w=q / (n * (k - 1)),
    )


def pairwise_wilcoxon(
    wide: pd.DataFrame, metric: str = "", pairs: Sequence[tuple[str, str]] | None = None
) -> list[WilcoxonResult]:
    """Wilcoxon signed-rank tests for each pair of conditions, Holm-corrected.

    Parameters
    ----------
    wide : DataFrame, shape (participants, conditions)
        As for :func:`friedman`; each pair uses its own complete cases.
    metric : str
        Name carried into the results.
    pairs : sequence of (str, str), optional
        Column pairs (a, b); default all pairs in column order.
    """
    if pairs is None:
        pairs = list(itertools.combinations(list(wide.columns), 2))
    raw: list[dict[str, object]] = []
    for a, b in pairs:
        both = wide[[a, b]].dropna()
        x = both[a].to_numpy(dtype=float)
        y = both[b].to_numpy(dtype=float)
        d = x - y
        n_nonzero = int(np.count_nonzero(d))
        row: dict[str, object] = {
            "a": a, "b": b, "n": int(d.size), "n_nonzero": n_nonzero,
            "median_difference": float(np.median(d)) if d.size else float("nan"),
        }
        if n_nonzero == 0:
            row.update(statistic=float("nan"), p=1.0, method="none", rbc=0.0)
        else:
            # scipy flips the signs of all n pairs (zero differences included), so
            # exact enumeration needs n_resamples >= 2**n, not 2**n_nonzero.
            exact = 2 ** int(d.size) <= EXACT_LIMIT
            method = stats.PermutationMethod(
                n_resamples=2 ** int(d.size) if exact else _MONTE_CARLO, rng=np.random.default_rng(0)
            )
            res = stats.wilcoxon(x, y, zero_method="wilcox", alternative="two-sided", method=method)
            rbc = float(pg.wilcoxon(x, y)["RBC"].iloc[0])
            row.update(statistic=float(res.statistic), p=float(res.pvalue),
                       method="exact" if exact else "monte-carlo", rbc=rbc)
        raw.append(row)
    if not raw:
        return []
    _, p_holm = pg.multicomp([float(r["p"]) for r in raw], method="holm")  # type: ignore[arg-type]
    return [
        WilcoxonResult(
            metric=metric,
            a=str(r["a"]),
            b=str(r["b"]),
            n=int(r["n"]),  # type: ignore[call-overload]
            n_nonzero=int(r["n_nonzero"]),  # type: ignore[call-overload]
            statistic=float(r["statistic"]),  # type: ignore[arg-type]
            p_exact=float(r["p"]),  # type: ignore[arg-type]
            p_holm=float(min(1.0, ph)),
            p_method=str(r["method"]),
            rank_biserial=float(r["rbc"]),  # type: ignore[arg-type]
            median_difference=float(r["median_difference"]),  # type: ignore[arg-type]
        )
        for r, ph in zip(raw, p_holm, strict=True)
    ]


def within_subject_tests(
    long: pd.DataFrame,
    *,
    value: str,
    metric: str,
    conditions: Sequence[str],
    subject: str = "participant_id",
    condition: str = "condition",
) -> tuple[list[FriedmanResult], list[WilcoxonResult]]:
    """Friedman and pairwise Wilcoxon tests for every metric of a long table.

    Parameters
    ----------
    long : DataFrame
        One row per (subject, condition, metric) with the ``value`` column.
    value, metric, subject, condition : str
        Column names.
    conditions : sequence of str
        Condition order (columns of the tests; pairs in this order).
    """
    friedmans: list[FriedmanResult] = []
    wilcoxons: list[WilcoxonResult] = []
    for name in pd.unique(long[metric]):
        part = long[long[metric] == name]
        wide = part.pivot_table(index=subject, columns=condition, values=value, aggfunc="first")
        wide = wide.reindex(columns=list(conditions))
        friedmans.append(friedman(wide, metric=str(name)))
        wilcoxons += pairwise_wilcoxon(wide, metric=str(name))
    return friedmans, wilcoxons
