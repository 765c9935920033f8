"""The cylindrical distance and kernel, exactly as the paper defines them (eqs. 3-6).

For feature maps ``a, b`` of shape (C, k, m) (C maps, k rows around the
circumference, m columns along the axis)::

    d_C(a, b) = min_{s in 0..k-1} ||a - tau_s(b)||_F^2 + Lambda(s)
    [tau_s(x)]_{c,i,j} = x_{c,(i-s) mod k,j}       (all C maps shift together)
    Lambda(s) = exp(min(s, k-s) / delta) - 1
    K(a, b) = exp(-gamma * d_C(a, b))

The squared distance at every shift comes from ``||a||^2 + ||b||^2 - 2<a, tau_s b>``
with one matrix product for all shifts (no loop over pairs).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "cylindrical_distances",
    "cylindrical_distances_reference",
    "cylindrical_kernel",
    "min_over_shifts",
    "shift_penalty",
    "shifted_sq_distances",
]

# Rows of A processed per block, so the (block, k * p) product stays small.
_BLOCK_BYTES = 64 * 2**20


def shift_penalty(k: int, delta: float) -> NDArray[np.float64]:
    """Lambda(s) = exp(min(s, k - s) / delta) - 1 for s = 0..k-1, shape (k,).

    Raises
    ------
    ValueError
        If ``k < 1`` or ``delta`` is not a positive finite number.
    """
    if int(k) != k or k < 1:
        raise ValueError(f"k must be a positive integer, got {k!r}")
    if not (np.isfinite(delta) and delta > 0):
        raise ValueError(f"delta must be a positive finite number, got {delta!r}")
    s = np.arange(int(k))
    return np.expm1(np.minimum(s, k - s) / float(delta))


def _check_maps(name: str, x: ArrayLike) -> NDArray[np.float64]:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array, got {type(x).__name__!r}") from exc
    if a.ndim != 4:
        raise ValueError(f"{name} must have shape (n, C, k, m), got shape {a.shape!r}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def _check_pair(A: ArrayLike, B: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # noqa: N803
    a = _check_maps("A", A)
    b = _check_maps("B", B)
    if a.shape[1:] != b.shape[1:]:
        raise ValueError(f"A maps have shape {a.shape[1:]!r} but B maps have shape {b.shape[1:]!r}")
    return a, b


def _all_rolls(x: NDArray[np.float64], shifts: NDArray[np.intp]) -> NDArray[np.float64]:
    """``out[q] = np.roll(x, shifts[q], axis=2)``, shape (len(shifts), *x.shape), filled in place."""
    out = np.empty((len(shifts), *x.shape))
    for q, s in enumerate(shifts):
        out[q] = np.roll(x, int(s), axis=2)
    return out


def _sq_blocks(a: NDArray[np.float64], b: NDArray[np.float64]) -> Iterator[tuple[int, int, NDArray[np.float64]]]:
    """Yield (start, stop, D) with D[s, i, j] = ||a[start + i] - tau_s(b[j])||^2, shape (k, stop - start, p).

    The smaller side is the one rolled: ||a - tau_s(b)|| = ||tau_{-s}(a) - b||,
    so classifying a few windows against many support vectors rolls only the windows.
    """
    n, k = a.shape[0], a.shape[2]
    p = b.shape[0]
    a_flat = a.reshape(n, -1)
    b_flat = b.reshape(p, -1)
    a_sq = np.einsum("ij,ij->i", a_flat, a_flat)
    b_sq = np.einsum("ij,ij->i", b_flat, b_flat)
    block = max(1, _BLOCK_BYTES // (8 * k * max(p, 1)))
    if n < p:
        back = (-np.arange(k)) % k  # tau_{-s}(a) for shift s of b
        for start in range(0, n, block):
            stop = min(n, start + block)
            rolled_a = _all_rolls(a[start:stop], back).reshape(-1, a_flat.shape[1])
            inner = (rolled_a @ b_flat.T).reshape(k, stop - start, p)
            sq = a_sq[None, start:stop, None] + b_sq[None, None, :] - 2.0 * inner
            yield start, stop, np.maximum(sq, 0.0, out=sq)
        return
    # b rolled by every shift: tau_s moves row (i - s) to row i, i.e. np.roll by +s.
    rolled = _all_rolls(b, np.arange(k)).reshape(k * p, -1)  # (k * p, C * k * m)
    for start in range(0, n, block):
        stop = min(n, start + block)
        inner = (a_flat[start:stop] @ rolled.T).reshape(stop - start, k, p).transpose(1, 0, 2)
        sq = a_sq[None, start:stop, None] + b_sq[None, None, :] - 2.0 * inner
        yield start, stop, np.maximum(sq, 0.0, out=sq)


def shifted_sq_distances(A: ArrayLike, B: ArrayLike) -> NDArray[np.float64]:  # noqa: N803
    """Squared Frobenius distances at every shift, ``D[s, i, j] = ||A_i - tau_s(B_j)||_F^2``.

    Parameters
    ----------
    A : array_like of shape (n, C, k, m)
    B : array_like of shape (p, C, k, m)

    Returns
    -------
    ndarray of shape (k, n, p), float64, clipped at 0
        Independent of ``delta`` and ``gamma``: a hyperparameter search
        computes it once and reuses it for every (delta, gamma, C).
        Memory is ``8 k n p`` bytes (2.3 MB for 160 x 160 on 11 rows).
    """
    a, b = _check_pair(A, B)
    out = np.empty((a.shape[2], a.shape[0], b.shape[0]))
    for start, stop, sq in _sq_blocks(a, b):
        out[:, start:stop] = sq
    return out


def min_over_shifts(sq: NDArray[np.float64], delta: float) -> NDArray[np.float64]:
    """``d_C`` from a (k, n, p) tensor of :func:`shifted_sq_distances`: min_s sq[s] + Lambda(s)."""
    penalty = shift_penalty(sq.shape[0], delta)
    d_c: NDArray[np.float64] = np.min(sq + penalty[:, None, None], axis=0)
    return d_c


def cylindrical_distances(A: ArrayLike, B: ArrayLike, delta: float) -> NDArray[np.float64]:  # noqa: N803
    """Cylindrical distance d_C between every map of A and every map of B (paper eqs. 4-6).

    Parameters
    ----------
    A : array_like of shape (n, C, k, m)
    B : array_like of shape (p, C, k, m)
        Feature maps; axis 2 (k rows) wraps around the cylinder.
    delta : float
        Shift-penalty scale of Lambda(s) = exp(min(s, k-s)/delta) - 1, > 0.

    Returns
    -------
    ndarray of shape (n, p), float64
        ``d[i, j] = min_s ||A_i - tau_s(B_j)||_F^2 + Lambda(s)``. Computed in
        blocks of rows of A, so memory stays near ``8 n p`` bytes.

    Raises
    ------
    ValueError
        On wrong ndim, mismatched map shapes, NaN/inf or a bad ``delta``.
    """
    a, b = _check_pair(A, B)
    penalty = shift_penalty(a.shape[2], delta)[:, None, None]
    out = np.empty((a.shape[0], b.shape[0]))
    for start, stop, sq in _sq_blocks(a, b):
        out[start:stop] = np.min(sq + penalty, axis=0)
    return out


def cylindrical_kernel(A: ArrayLike, B: ArrayLike, gamma: float, delta: float) -> NDArray[np.float64]:  # noqa: N803
    """The cylindrical kernel K = exp(-gamma * d_C(A, B)), shape (n, p).

    Not positive semi-definite in general (d_C is a minimum over shifts).
    """
    if not (np.isfinite(gamma) and gamma > 0):
        raise ValueError(f"gamma must be a positive finite number, got {gamma!r}")
    return np.exp(-gamma * cylindrical_distances(A, B, delta))


def cylindrical_distances_reference(A: ArrayLike, B: ArrayLike, delta: float) -> NDArray[np.float64]:  # noqa: N803
    """Literal per-pair, per-shift loop over the paper's equations (slow; for tests and benchmarks)."""
    a, b = _check_pair(A, B)
    k = a.shape[2]
    out = np.empty((a.shape[0], b.shape[0]))
    for i in range(a.shape[0]):
        for j in range(b.shape[0]):
            best = np.inf
            for s in range(k):
                shifted = np.empty_like(b[j])
                for r in range(k):
                    shifted[:, r, :] = b[j][:, (r - s) % k, :]
                cost = float(np.sum((a[i] - shifted) ** 2)) + (np.exp(min(s, k - s) / delta) - 1.0)
                best = min(best, cost)
            out[i, j] = best
    return out
