"""The cylindrical distance against the paper's equations, computed literally."""

from __future__ import annotations

import numpy as np
import pytest

from interfaces.tactile.kernel import (
    cylindrical_distances,
    cylindrical_distances_reference,
    cylindrical_kernel,
    shift_penalty,
    shifted_sq_distances,
)


def _literal(a: np.ndarray, b: np.ndarray, delta: float) -> float:
    """d_C for one pair straight from eqs. 4-6, written independently of the module."""
    k = a.shape[1]
    costs = []
    for s in range(k):
        tau = np.array(
            [[[b[c, (i - s) % k, j] for j in range(a.shape[2])] for i in range(k)] for c in range(a.shape[0])]
        )
        costs.append(((a - tau) ** 2).sum() + np.exp(min(s, k - s) / delta) - 1.0)
    return min(costs)


@pytest.mark.parametrize(("k", "m", "c", "delta"), [(11, 5, 4, 1.0), (7, 3, 2, 0.5), (4, 1, 1, 3.0), (1, 2, 3, 2.0)])
def test_matches_literal_equations(k: int, m: int, c: int, delta: float) -> None:
    rng = np.random.default_rng(k * 100 + m)
    A = rng.normal(size=(4, c, k, m))
    B = rng.normal(size=(3, c, k, m))
    d = cylindrical_distances(A, B, delta=delta)
    expected = np.array([[_literal(a, b, delta) for b in B] for a in A])
    assert d.shape == (4, 3)
    np.testing.assert_allclose(d, expected, rtol=1e-9)
    np.testing.assert_allclose(cylindrical_distances_reference(A, B, delta), expected, rtol=1e-12)


def test_gram_160_matches_reference_within_1e_9() -> None:
    rng = np.random.default_rng(0)
    A = rng.normal(size=(160, 4, 11, 5))
    fast = cylindrical_distances(A, A, delta=1.0)
    slow = cylindrical_distances_reference(A[:12], A, delta=1.0)
    assert np.max(np.abs(fast[:12] - slow)) <= 1e-9 * np.max(np.abs(slow))


def test_lambda_values() -> None:
    lam = shift_penalty(11, 2.0)
    assert lam[0] == 0.0
    assert lam[1] == pytest.approx(np.exp(0.5) - 1)
    assert lam[5] == pytest.approx(np.exp(2.5) - 1)
    assert lam[6] == pytest.approx(lam[5])  # min(6, 11 - 6) = 5
    np.testing.assert_allclose(lam[1:], lam[1:][::-1])  # symmetric round the cylinder
    with pytest.raises(ValueError, match=r"delta must be a positive finite number, got -1\.0"):
        shift_penalty(11, -1.0)
    with pytest.raises(ValueError, match=r"k must be a positive integer, got 0"):
        shift_penalty(0, 1.0)


def test_known_shift_is_recovered() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(1, 4, 11, 5))
    b = np.roll(a, 3, axis=2)  # b = tau_3(a), so a = tau_8(b) = tau_{-3}(b)
    sq = shifted_sq_distances(a, b)[:, 0, 0]
    assert int(np.argmin(sq)) == 8
    assert sq[8] == pytest.approx(0.0, abs=1e-9)
    # the distance is only the penalty of that shift: Lambda(min(8, 3)) = e^{3/delta} - 1
    assert cylindrical_distances(a, b, delta=2.0)[0, 0] == pytest.approx(np.exp(1.5) - 1, abs=1e-9)


def test_symmetry_and_zero_diagonal() -> None:
    A = np.random.default_rng(4).normal(size=(20, 4, 11, 5))
    d = cylindrical_distances(A, A, delta=1.0)
    np.testing.assert_allclose(d, d.T, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(np.diag(d), 0.0, atol=1e-9)
    assert (d >= 0).all()


def test_kernel_values() -> None:
    # By hand: b is a with one taxel 2 higher and its rows turned by 1 (Lambda(1) = e^{1/2} - 1 at
    # delta = 2): d_C(a, b) = min(||a - b||^2 at s = 0, 4 + Lambda(1) at s = 1), K = exp(-gamma d_C).
    a = np.zeros((1, 1, 5, 2))
    a[0, 0, 1, 0] = 3.0
    b = np.roll(a, 1, axis=2)
    b[0, 0, 2, 0] += 2.0
    K = cylindrical_kernel(a, b, gamma=0.1, delta=2.0)
    assert K[0, 0] == pytest.approx(np.exp(-0.1 * min(9.0 + 25.0, 4.0 + np.exp(0.5) - 1.0)), rel=1e-12)
    # Against the literal equations (written independently above), for random maps.
    A = np.random.default_rng(5).normal(size=(3, 2, 5, 2))
    K = cylindrical_kernel(A, A, gamma=0.1, delta=1.0)
    expected = np.exp(-0.1 * np.array([[_literal(x, y, 1.0) for y in A] for x in A]))
    np.testing.assert_allclose(K, expected, rtol=1e-12)
    with pytest.raises(ValueError, match=r"gamma must be a positive finite number, got 0"):
        cylindrical_kernel(A, A, gamma=0, delta=1.0)


def test_blocks_give_the_same_answer(monkeypatch: pytest.MonkeyPatch) -> None:
    import interfaces.tactile.kernel as kernel

    A = np.random.default_rng(6).normal(size=(30, 4, 11, 5))
    whole = kernel.shifted_sq_distances(A, A)
    d_whole = kernel.cylindrical_distances(A, A, 1.0)
    monkeypatch.setattr(kernel, "_BLOCK_BYTES", 8 * 11 * 30 * 7)  # 7 rows per block
    np.testing.assert_allclose(kernel.shifted_sq_distances(A, A), whole, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(kernel.cylindrical_distances(A, A, 1.0), d_whole, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(kernel.min_over_shifts(whole, 1.0), d_whole, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize(
    ("A", "B", "match"),
    [
        (np.zeros((2, 4, 11)), np.zeros((2, 4, 11, 5)), r"A must have shape \(n, C, k, m\), got shape \(2, 4, 11\)"),
        (
            np.zeros((2, 4, 11, 5)),
            np.zeros((2, 4, 10, 5)),
            r"A maps have shape \(4, 11, 5\) but B maps have shape \(4, 10, 5\)",
        ),
        (np.full((1, 1, 2, 2), np.nan), np.zeros((1, 1, 2, 2)), r"A contains NaN or inf"),
    ],
)
def test_bad_input(A: np.ndarray, B: np.ndarray, match: str) -> None:  # noqa: N803
    with pytest.raises(ValueError, match=match):
        cylindrical_distances(A, B, delta=1.0)
