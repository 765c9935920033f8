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


def _enumerated_friedman_p(data: np.ndarray) -> float:
    """The exact p by brute force: scipy's permutation_test over all (k!)**n relabellings."""
    from scipy import stats

    def statistic(*s, axis=-1):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.nan_to_num(stats.friedmanchisquare(*s, axis=axis).statistic, nan=0.0)

    return stats.permutation_test(tuple(data.T), statistic, permutation_type="samples", vectorized=True,
                                  n_resamples=np.inf, alternative="greater").pvalue


@pytest.mark.parametrize(("n", "k", "high", "seed"), [(2, 3, 3, 1), (3, 3, 2, 2), (5, 3, 3, 3), (6, 3, 10, 4),
                                                       (4, 4, 2, 5), (2, 5, 3, 6)])
def test_exact_friedman_p_equals_full_enumeration(n, k, high, seed):
    # small integer ratings: many ties within and across participants
    data = np.random.default_rng(seed).integers(1, high + 1, (n, k)).astype(float)
    data[0, :2] = [1.0, 2.0]  # at least one participant varies
    res = friedman(pd.DataFrame(data))
    assert res.p_method == "exact"
    assert res.p_exact == pytest.approx(_enumerated_friedman_p(data), abs=1e-12)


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


def test_no_variation_is_not_computable_not_an_error():
    wide = pd.DataFrame([[5, 5, 5]] * 4, columns=["a", "b", "c"])
    res = friedman(wide)
    assert math.isnan(res.statistic) and res.p_method == "none" and not res.computable
    assert res.note == "not computable: each of the 4 participants gave the same value in every condition"
    pairs = pairwise_wilcoxon(wide)
    assert all(math.isnan(r.p_exact) and math.isnan(r.p_holm) and not r.computable for r in pairs)
    assert {r.note for r in pairs} == {"not computable: all 4 pairs are tied (no non-zero difference)"}
    assert all(r.median_difference == 0.0 for r in pairs)


def test_one_participant_is_not_computable():
    wide = pd.DataFrame([[6, 4, 2]], columns=["a", "b", "c"], index=["sub-P01"])
    res = friedman(wide)
    assert res.note == "not computable: 1 participant with a value in every condition (at least 2 needed)"
    assert math.isnan(res.p_exact) and math.isnan(res.kendall_w) and res.n == 1
    pairs = {(r.a, r.b): r for r in pairwise_wilcoxon(wide)}
    assert pairs[("a", "b")].note == (
        "not computable: 1 pair with a non-zero difference, of 1 (at least 2 needed)"
    )
    assert pairs[("a", "c")].median_difference == 4.0 and math.isnan(pairs[("a", "c")].statistic)


def test_a_pair_that_is_not_computable_stays_in_holm_as_p_one():
    # a - b: 2, 3, 4 -> exact p = 2/8 = 0.25; b - c: -2, -3, -5 -> 0.25;
    # a - c: 0, 0, -1 -> one non-zero difference: not computable, p = 1 in the family.
    # Holm over 3: sorted 0.25, 0.25, 1 -> 3 * 0.25 = 0.75, max(0.75, 2 * 0.25) = 0.75
    # (dropping the untestable pair would give 2 * 0.25 = 0.5).
    wide = pd.DataFrame({"a": [5, 6, 7], "b": [3, 3, 3], "c": [5, 6, 8]})
    res = {(r.a, r.b): r for r in pairwise_wilcoxon(wide)}
    assert res[("a", "b")].p_exact == pytest.approx(0.25) and res[("a", "b")].p_holm == pytest.approx(0.75)
    assert res[("b", "c")].p_holm == pytest.approx(0.75) and res[("b", "c")].note == ""
    ac = res[("a", "c")]
    assert (ac.n, ac.n_nonzero, ac.p_method) == (3, 1, "none")
    assert ac.note == "not computable: 1 pair with a non-zero difference, of 3 (at least 2 needed)"
    assert math.isnan(ac.p_holm) and math.isnan(ac.rank_biserial)
    # Friedman on the same rows, by hand: ranks (2.5,1,2.5) (2.5,1,2.5) (2,1,3), R = 7, 3, 8;
    # Q0 = 12/36 * (49 + 9 + 64) - 36 = 4.6667; C = 1 - 12/72; Q = 5.6; W = 5.6 / 6
    f = friedman(wide)
    assert f.statistic == pytest.approx(5.6) and f.kendall_w == pytest.approx(5.6 / 6) and f.note == ""


def test_missing_metric_and_two_conditions_are_not_computable():
    long = pd.DataFrame({"participant_id": ["p1", "p1"], "condition": ["a", "b"], "metric": ["m", "m"],
                         "value": [float("nan"), float("nan")]})
    f, w = within_subject_tests(long, value="value", metric="metric", conditions=["a", "b", "c"],
                                metrics=["m", "absent"])
    assert [r.metric for r in f] == ["m", "absent"]
    assert {r.note for r in f} == {"not computable: no participant has a value in every condition"}
    assert {r.note for r in w} == {"not computable: no participant has a value in both conditions"}
    assert len(w) == 6 and all(math.isnan(r.median_difference) for r in w)
    two = friedman(pd.DataFrame({"a": [1, 2, 3], "b": [2, 3, 5]}))
    assert two.note == "not computable: the Friedman test needs 3 or more conditions, this metric has 2"


def test_within_subject_tests_uses_complete_cases():
    long = MENTAL.rename_axis("participant_id").reset_index().melt(
        id_vars="participant_id", var_name="condition", value_name="value"
    )
    long["metric"] = "mental"
    long = long[~((long["participant_id"] == "sub-P04") & (long["condition"] == "joystick"))]
    f, w = within_subject_tests(long, value="value", metric="metric", conditions=["voice", "joystick", "tactile"])
    assert f[0].n == 3
    assert {(r.a, r.b): r.n for r in w}[("voice", "tactile")] == 4
