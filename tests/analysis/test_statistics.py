"""Friedman, Kendall's W and Wilcoxon/Holm against numbers computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pingouin as pg
import pytest

from analysis.statistics import friedman, min_holm_p, min_wilcoxon_p, pairwise_wilcoxon, within_subject_tests

# "mental" raw ratings of the fixture (voice, joystick, tactile), one row per participant.
MENTAL = pd.DataFrame(
    [[6, 4, 2], [7, 5, 3], [5, 6, 2], [8, 3, 3]],
    columns=["voice", "joystick", "tactile"],
    index=["sub-P01", "sub-P02", "sub-P03", "sub-P04"],
)


def test_friedman_by_hand():
    res = friedman(MENTAL, metric="mental")
    # Within-participant ranks: (3,2,1) (3,2,1) (2,3,1) (3,1.5,1.5)
    # rank sums R = 11, 8.5, 4.5; n = 4, k = 3
    # Q0 = 12 / (n k (k+1)) * sum R^2 - 3 n (k+1) = 12/48 * (121 + 72.25 + 20.25) - 48 = 5.375
    # tie correction C = 1 - sum(t^3 - t) / (n (k^3 - k)) = 1 - 6 / 96 = 0.9375
    # Q = 5.375 / 0.9375 = 5.733333
    assert res.statistic == pytest.approx(5.733333333, rel=1e-9)
    assert (res.n, res.k, res.df) == (4, 3, 2)
    # Kendall's W = Q / (n (k - 1)) = 5.7333 / 8 = 0.716667
    assert res.kendall_w == pytest.approx(0.716666667, rel=1e-9)
    # chi-square with 2 df: p = exp(-Q / 2) = exp(-2.866667) = 0.056888
    assert res.p_asymptotic == pytest.approx(math.exp(-5.733333333 / 2), rel=1e-6)
    assert res.p_method == "exact"
    assert 0.0 < res.p_exact < 1.0


def test_friedman_agrees_with_pingouin():
    long = MENTAL.rename_axis("pid").reset_index().melt(id_vars="pid", var_name="cond", value_name="v")
    ref = pg.friedman(long, dv="v", within="cond", subject="pid")
    res = friedman(MENTAL)
    assert res.kendall_w == pytest.approx(float(ref["W"].iloc[0]))
    assert res.p_asymptotic == pytest.approx(float(ref["p_unc"].iloc[0]))


def test_exact_friedman_p_of_a_perfect_ordering():
    # Every participant ranks the conditions 3 > 2 > 1: Q = n (k-1) = 8 for n = 4.
    # Of the 6**4 = 1296 relabellings, Q = 8 only when all four share one ordering:
    # 6 of them -> exact p = 6 / 1296 = 0.0046296.
    wide = pd.DataFrame([[3, 2, 1]] * 4, columns=["a", "b", "c"])
    wide.iloc[:, 0] += np.arange(4)  # vary the values, keep the ranks
    res = friedman(wide)
    assert res.statistic == pytest.approx(8.0)
    assert res.kendall_w == pytest.approx(1.0)
    assert res.p_exact == pytest.approx(6 / 1296)


def test_wilcoxon_exact_and_holm_by_hand():
    res = {(r.a, r.b): r for r in pairwise_wilcoxon(MENTAL, metric="mental")}
    vt = res[("voice", "tactile")]
    # differences voice - tactile: 4, 4, 3, 5: all positive; of 2**4 = 16 sign patterns
    # only all-plus and all-minus are as extreme: p = 2/16 = 0.125
    assert vt.p_exact == pytest.approx(0.125)
    assert vt.statistic == 0.0 and vt.rank_biserial == pytest.approx(1.0)
    jt = res[("joystick", "tactile")]
    # differences 2, 2, 4, 0: the zero is dropped, 3 positive: p = 2/8 = 0.25
    assert (jt.n, jt.n_nonzero) == (4, 3)
    assert jt.p_exact == pytest.approx(0.25)
    vj = res[("voice", "joystick")]
    # differences 2, 2, -1, 5: ranks 2.5, 2.5, 1, 4 -> W- = 1; sign patterns with a
    # rank sum <= 1 on one side: {}, {1} each way -> 4/16 = 0.25
    assert vj.p_exact == pytest.approx(0.25)
    # Holm: sorted p 0.125, 0.25, 0.25 -> 3*0.125 = 0.375, max(0.375, 2*0.25) = 0.5, 0.5
    assert vt.p_holm == pytest.approx(0.375)
    assert jt.p_holm == pytest.approx(0.5) and vj.p_holm == pytest.approx(0.5)
    # rank-biserial, voice - joystick: (W+ - W-) / (W+ + W-) = (9 - 1) / 10 = 0.8
    assert vj.rank_biserial == pytest.approx(0.8)


@pytest.mark.parametrize(("n", "expected"), [(4, 0.375), (5, 0.1875), (6, 0.09375), (7, 0.046875)])
def test_min_holm_p(n, expected):
    # 3 pairs * 2 / 2**n
    assert min_holm_p(n) == pytest.approx(expected)
    assert min_wilcoxon_p(n) == pytest.approx(2 / 2**n)


def test_min_holm_p_is_reached():
    # n = 6 all-positive differences in all three pairs: each exact p = 2/64, Holm -> 3/32
    wide = pd.DataFrame({"a": np.arange(6) + 20.0, "b": np.arange(6) + 10.0, "c": np.arange(6) * 1.5})
    ps = [r.p_holm for r in pairwise_wilcoxon(wide)]
    assert min(ps) == pytest.approx(min_holm_p(6))
    assert min(ps) > 0.05


def test_no_variation_gives_nan_not_an_error():
    wide = pd.DataFrame([[5, 5, 5]] * 4, columns=["a", "b", "c"])
    res = friedman(wide)
    assert math.isnan(res.statistic) and res.p_method == "none"
    assert all(r.p_exact == 1.0 for r in pairwise_wilcoxon(wide))


def test_within_subject_tests_uses_complete_cases():
    long = MENTAL.rename_axis("participant_id").reset_index().melt(
        id_vars="participant_id", var_name="condition", value_name="value"
    )
    long["metric"] = "mental"
    long = long[~((long["participant_id"] == "sub-P04") & (long["condition"] == "joystick"))]
    f, w = within_subject_tests(long, value="value", metric="metric", conditions=["voice", "joystick", "tactile"])
    assert f[0].n == 3
    assert {(r.a, r.b): r.n for r in w}[("voice", "tactile")] == 4
