"""Within-subject tests for three (or more) conditions, as pure functions.

Per metric: the Friedman test with Kendall's W, then pairwise Wilcoxon
signed-rank tests with Holm's correction and the rank-biserial correlation.
p-values are exact (complete enumeration of the within-subject permutations)
whenever that is feasible, which it is for any pilot-sized study; the
asymptotic chi-square p of the Friedman test is reported alongside.

With n participants, the smallest two-sided p a Wilcoxon signed-rank test can
give is 2 / 2**n, so after Holm over m pairs no pair can go below
``m * 2 / 2**n``: :func:`min_holm_p`. For m = 3 that is above 0.05 for n < 7.

A test that cannot be computed (too few participants, every pair tied, every
value missing, fewer than three conditions) is not an error: its result has
NaN numbers and a ``note`` that starts with ``"not computable: "`` and says
why, so a pilot's first participants still get a whole report.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
import pingouin as pg
from scipy import stats

__all__ = [
    "EXACT_LIMIT",
    "MIN_NONZERO_PAIRS",
    "NOT_COMPUTABLE",
    "FriedmanResult",
    "WilcoxonResult",
    "friedman",
    "min_holm_p",
    "min_wilcoxon_p",
    "pairwise_wilcoxon",
    "within_subject_tests",
]

EXACT_LIMIT = 300_000
"""Largest number of sign flips (Wilcoxon) or distinct rank-sum vectors (Friedman)
counted exactly; above it, Monte Carlo."""
_MONTE_CARLO = 100_000
MIN_NONZERO_PAIRS = 2
"""Fewest non-zero differences a Wilcoxon test is computed on (with one, p is 1 whatever the data)."""
NOT_COMPUTABLE = "not computable: "
"""Prefix of the ``note`` of a test that could not be computed."""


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
    note : str
        Empty when computed; else ``"not computable: <why>"`` (and the
        numbers are NaN, ``p_method`` is ``"none"``).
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
    note: str = ""

    @property
    def computable(self) -> bool:
        """Whether the test was computed (else ``note`` says why not)."""
        return not self.note.startswith(NOT_COMPUTABLE)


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
        ``p_exact`` after Holm's correction over the pairs of this metric (a
        pair that is not computable counts as p = 1 in the family, so the
        family stays the planned pairs; its own ``p_holm`` is NaN).
    p_method : str
        ``"exact"`` or ``"monte-carlo"``.
    rank_biserial : float
        Matched-pairs rank-biserial correlation, -1..1, positive when a > b.
    median_difference : float
        Median of a - b (NaN without a complete pair).
    note : str
        Empty when computed; else ``"not computable: <why>"`` (statistic, p
        and rank-biserial NaN, ``p_method`` ``"none"``).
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
    note: str = ""

    @property
    def computable(self) -> bool:
        """Whether the test was computed (else ``note`` says why not)."""
        return not self.note.startswith(NOT_COMPUTABLE)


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


def _participants(n: int) -> str:
    return f"{n} participant" if n == 1 else f"{n} participants"


def _friedman_blocker(data: np.ndarray) -> str:
    """Why a Friedman test cannot be computed on ``data`` (n, k), or ``""``."""
    n, k = data.shape
    if k < 3:
        return f"the Friedman test needs 3 or more conditions, this metric has {k}"
    if n == 0:
        return "no participant has a value in every condition"
    if n == 1:
        return "1 participant with a value in every condition (at least 2 needed)"
    if np.all(data == data[:, :1]):
        return f"each of the {_participants(n)} gave the same value in every condition"
    return ""


def _wilcoxon_blocker(n: int, n_nonzero: int) -> str:
    """Why a Wilcoxon test on ``n`` pairs, ``n_nonzero`` of them non-zero, cannot be computed, or ``""``."""
    if n == 0:
        return "no participant has a value in both conditions"
    if n_nonzero == 0:
        return "the only pair is tied" if n == 1 else f"all {n} pairs are tied (no non-zero difference)"
    if n_nonzero < MIN_NONZERO_PAIRS:
        return f"{n_nonzero} pair with a non-zero difference, of {n} (at least {MIN_NONZERO_PAIRS} needed)"
    return ""


def _exact_friedman_p(data: np.ndarray) -> float | None:
    """Exact permutation p of the Friedman statistic, or None when too many states.

    Under the null each participant's k values are equally likely in any of
    the k! orders, and Q is an increasing function of S = sum_j R_j**2, the
    rank sums R_j (the tie correction is the same in every relabelling). The
    distribution of the rank-sum vector over all (k!)**n relabellings is the
    n-fold convolution of each participant's k! rank orders, so it is counted
    exactly without enumerating the relabellings. Ranks are doubled (midranks
    are multiples of 1/2), so S and the comparison with the observed S are
    integer: the same p as ``scipy.stats.permutation_test``'s full enumeration.

    Parameters
    ----------
    data : ndarray of shape (n, k)
        Complete cases, participants x conditions.
    """
    ranks = np.rint(2 * stats.rankdata(data, axis=1)).astype(int)
    observed = int(np.sum(ranks.sum(axis=0) ** 2))
    counts: Counter[tuple[int, ...]] = Counter({(0,) * data.shape[1]: 1})
    for row in ranks:
        orders = Counter(itertools.permutations(row.tolist()))
        step: Counter[tuple[int, ...]] = Counter()
        for sums, count in counts.items():
            for order, multiplicity in orders.items():
                step[tuple(a + b for a, b in zip(sums, order, strict=True))] += count * multiplicity
        if len(step) > EXACT_LIMIT:
            return None
        counts = step
    total = math.factorial(data.shape[1]) ** data.shape[0]
    extreme = sum(count for sums, count in counts.items() if sum(r * r for r in sums) >= observed)
    return float(extreme / total)


def _monte_carlo_friedman_p(data: np.ndarray) -> float:
    """Monte Carlo permutation p of the Friedman statistic (``_MONTE_CARLO`` relabellings)."""

    def statistic(*s: np.ndarray, axis: int = -1) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            chi2: np.ndarray = np.nan_to_num(stats.friedmanchisquare(*s, axis=axis).statistic, nan=0.0)
            return chi2

    perm = stats.permutation_test(
        tuple(data.T),
        statistic,
        permutation_type="samples",
        vectorized=True,
        n_resamples=_MONTE_CARLO,
        alternative="greater",
        rng=np.random.default_rng(0),
    )
    return float(perm.pvalue)


def friedman(wide: pd.DataFrame, metric: str = "") -> FriedmanResult:
    """Friedman test with Kendall's W on a participants x conditions table.

    Parameters
    ----------
    wide : DataFrame, shape (participants, conditions)
        One value per participant (row) and condition (column); rows with a
        missing value are dropped.
    metric : str
        Name carried into the result.

    Returns
    -------
    FriedmanResult
        With NaN numbers and a ``"not computable: ..."`` note when fewer than
        two participants have complete data, fewer than three conditions
        exist, or every participant's values are all equal.
    """
    data = _complete(wide).to_numpy(dtype=float)
    n, k = data.shape
    nan = float("nan")
    blocker = _friedman_blocker(data)
    if blocker:
        return FriedmanResult(metric, n, k, nan, k - 1, nan, nan, "none", nan, note=NOT_COMPUTABLE + blocker)
    chi2 = stats.friedmanchisquare(*data.T)
    p_exact = _exact_friedman_p(data)
    exact = p_exact is not None
    if p_exact is None:
        p_exact = _monte_carlo_friedman_p(data)
    q = float(chi2.statistic)
    return FriedmanResult(
        metric=metric,
        n=n,
        k=k,
        statistic=q,
        df=k - 1,
        p_asymptotic=float(chi2.pvalue),
        p_exact=p_exact,
        p_method="exact" if exact else "monte-carlo",
        kendall_w=q / (n * (k - 1)),
    )


def _wilcoxon_pair(x: np.ndarray, y: np.ndarray, metric: str, a: str, b: str) -> WilcoxonResult:
    """One signed-rank test on complete pairs ``x``, ``y`` (shape (n,)), before Holm."""
    d = x - y
    n, n_nonzero = int(d.size), int(np.count_nonzero(d))
    nan = float("nan")
    median = float(np.median(d)) if n else nan
    blocker = _wilcoxon_blocker(n, n_nonzero)
    if blocker:
        return WilcoxonResult(metric, a, b, n, n_nonzero, nan, nan, nan, "none", nan, median,
                              note=NOT_COMPUTABLE + blocker)
    # scipy flips the signs of all n pairs (zero differences included), so
    # exact enumeration needs n_resamples >= 2**n, not 2**n_nonzero.
    exact = 2**n <= EXACT_LIMIT
    method = stats.PermutationMethod(n_resamples=2**n if exact else _MONTE_CARLO, rng=np.random.default_rng(0))
    res = stats.wilcoxon(x, y, zero_method="wilcox", alternative="two-sided", method=method)
    rbc = float(pg.wilcoxon(x, y)["RBC"].iloc[0])
    return WilcoxonResult(metric, a, b, n, n_nonzero, float(res.statistic), float(res.pvalue), nan,
                          "exact" if exact else "monte-carlo", rbc, median)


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

    Returns
    -------
    list of WilcoxonResult
        One per pair. A pair with fewer than :data:`MIN_NONZERO_PAIRS`
        non-zero differences is not computable (NaN p, a note saying why) and
        counts as p = 1 in Holm's family, which stays the planned pairs.
    """
    if pairs is None:
        pairs = list(itertools.combinations(list(wide.columns), 2))
    results = []
    for a, b in pairs:
        both = wide[[a, b]].dropna()
        results.append(_wilcoxon_pair(both[a].to_numpy(dtype=float), both[b].to_numpy(dtype=float), metric, a, b))
    if not results:
        return []
    family = [r.p_exact if r.computable else 1.0 for r in results]
    _, p_holm = pg.multicomp(family, method="holm")
    return [
        replace(r, p_holm=float(min(1.0, ph)) if r.computable else float("nan"))
        for r, ph in zip(results, p_holm, strict=True)
    ]


def within_subject_tests(
    long: pd.DataFrame,
    *,
    value: str,
    metric: str,
    conditions: Sequence[str],
    subject: str = "participant_id",
    condition: str = "condition",
    metrics: Sequence[str] | None = None,
) -> tuple[list[FriedmanResult], list[WilcoxonResult]]:
    """Friedman and pairwise Wilcoxon tests for every metric of a long table.

    Parameters
    ----------
    long : DataFrame
        One row per (subject, condition, metric) with the ``value`` column
        (NaN: missing).
    value, metric, subject, condition : str
        Column names.
    conditions : sequence of str
        Condition order (columns of the tests; pairs in this order).
    metrics : sequence of str, optional
        The metrics to test, in this order; a metric with no rows gets
        not-computable results rather than none. Default: those in ``long``.
    """
    friedmans: list[FriedmanResult] = []
    wilcoxons: list[WilcoxonResult] = []
    for name in pd.unique(long[metric]) if metrics is None else metrics:
        part = long[long[metric] == name]
        wide = part.pivot_table(index=subject, columns=condition, values=value, aggfunc="first")
        wide = wide.reindex(columns=list(conditions))
        friedmans.append(friedman(wide, metric=str(name)))
        wilcoxons += pairwise_wilcoxon(wide, metric=str(name))
    return friedmans, wilcoxons
