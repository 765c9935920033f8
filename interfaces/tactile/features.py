"""Feature maps of one-second tactile windows (paper Section III-B).

A window of ``T`` frames of the ``rows x cols`` skin collapses into four maps of
the same ``rows x cols`` shape, so the cylindrical topology survives: rows run
around the circumference (and wrap), columns along the handle's axis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from interfaces.compat import Self

__all__ = ["FEATURE_NAMES", "FeatureExtractor", "Flattener", "MapStandardizer", "extract_features"]

#: Names of the four maps, in channel order.
FEATURE_NAMES: tuple[str, ...] = ("mean", "max", "std", "gradient")


def _check_windows(windows: ArrayLike) -> NDArray[np.float64]:
    try:
        x = np.asarray(windows, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"windows must be a numeric array, got {type(windows).__name__!r}") from exc
    if x.ndim != 4:
        raise ValueError(f"windows must have shape (n, T, rows, cols), got shape {x.shape!r}")
    if x.shape[1] < 2:
        raise ValueError(f"windows need at least 2 frames (T >= 2), got T={x.shape[1]!r}")
    if x.shape[0] < 1 or x.shape[2] < 1 or x.shape[3] < 1:
        raise ValueError(f"windows must not be empty, got shape {x.shape!r}")
    if not np.all(np.isfinite(x)):
        bad = np.argwhere(~np.isfinite(x))[0]
        raise ValueError(f"windows contain NaN or inf (first at index {tuple(int(i) for i in bad)!r})")
    return x


def extract_features(windows: ArrayLike) -> NDArray[np.float64]:
    """Collapse raw windows into the four per-taxel feature maps.

    Parameters
    ----------
    windows : array_like of shape (n, T, rows, cols)
        ``n`` windows of ``T >= 2`` frames (pressure, arbitrary units). Axis 2
        (rows) runs around the circumference and wraps; axis 3 (cols) runs
        along the handle and does not.

    Returns
    -------
    ndarray of shape (n, 4, rows, cols), float64
        Channel 0, mean: ``mu[i, j] = (1/T) sum_t x[t, i, j]``.
        Channel 1, max: ``max_t x[t, i, j]``.
        Channel 2, std: population standard deviation over time,
        ``sqrt((1/T) sum_t (x[t, i, j] - mu[i, j])**2)``.
        Channel 3, spatial gradient magnitude of the mean map,
        ``sqrt(g_r**2 + g_c**2)`` with the wrapping central difference along
        rows ``g_r[i, j] = (mu[(i+1) % rows, j] - mu[(i-1) % rows, j]) / 2``
        (the neighbour across the seam is used) and ``numpy.gradient`` along
        columns ``g_c`` (central difference inside, one-sided difference at the
        two ends; zero when ``cols == 1``).

    Raises
    ------
    ValueError
        If ``windows`` is not 4-D, has fewer than 2 frames, is empty, or
        contains NaN or inf.
    """
    x = _check_windows(windows)
    mean = x.mean(axis=1)
    peak = x.max(axis=1)
    std = x.std(axis=1)
    g_rows = (np.roll(mean, -1, axis=1) - np.roll(mean, 1, axis=1)) / 2.0
    g_cols = np.gradient(mean, axis=2) if mean.shape[2] > 1 else np.zeros_like(mean)
    gradient = np.hypot(g_rows, g_cols)
    return np.stack([mean, peak, std, gradient], axis=1)


class FeatureExtractor(TransformerMixin, BaseEstimator):
    """scikit-learn transformer wrapping :func:`extract_features` (stateless).

    ``transform`` maps raw windows (n, T, rows, cols) to maps (n, 4, rows, cols).
    """

    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> Self:  # noqa: N803 (sklearn names)
        """Check ``X`` and return ``self`` (nothing is learned)."""
        x = _check_windows(X)
        self.n_features_in_ = int(np.prod(x.shape[1:]))
        self.window_shape_ = tuple(int(s) for s in x.shape[1:])
        return self

    def transform(self, X: ArrayLike) -> NDArray[np.float64]:  # noqa: N803
        """Return the feature maps of ``X``, shape (n, 4, rows, cols)."""
        check_is_fitted(self, "window_shape_")
        x = _check_windows(X)
        if x.shape[2:] != self.window_shape_[1:]:
            raise ValueError(
                f"windows have a {x.shape[2:]!r} skin, expected {self.window_shape_[1:]!r} as in fit"
            )
        return extract_features(x)


class MapStandardizer(TransformerMixin, BaseEstimator):
    """Standardise each feature map (channel) with one mean and one scale.

    The mean and standard deviation of channel ``c`` are taken over all
    training samples and taxels, so every taxel of a map is scaled alike and a
    rotational shift of the input stays a rotational shift of the output
    (a per-taxel scaler would break that).

    Attributes
    ----------
    mean_ : ndarray of shape (C,)
    scale_ : ndarray of shape (C,)
        Standard deviation per channel (1 where it is 0).
    """

    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> Self:  # noqa: N803
        """Learn the per-channel mean and scale of maps ``X`` (n, C, k, m)."""
        x = np.asarray(X, dtype=np.float64)
        if x.ndim != 4:
            raise ValueError(f"maps must have shape (n, C, k, m), got shape {x.shape!r}")
        self.mean_ = x.mean(axis=(0, 2, 3))
        scale = x.std(axis=(0, 2, 3))
        self.scale_ = np.where(scale > 0, scale, 1.0)
        self.n_channels_ = x.shape[1]
        return self

    def transform(self, X: ArrayLike) -> NDArray[np.float64]:  # noqa: N803
        """Return ``(X - mean_) / scale_`` per channel, shape unchanged."""
        check_is_fitted(self, "scale_")
        x = np.asarray(X, dtype=np.float64)
        if x.ndim != 4 or x.shape[1] != self.n_channels_:
            raise ValueError(
                f"maps must have shape (n, {self.n_channels_}, k, m), got shape {x.shape!r}"
            )
        scaled: NDArray[np.float64] = (x - self.mean_[None, :, None, None]) / self.scale_[None, :, None, None]
        return scaled


class Flattener(TransformerMixin, BaseEstimator):
    """Flatten every sample to one vector: (n, ...) -> (n, prod(...)), for vector classifiers."""

    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> Self:  # noqa: N803
        """Remember the sample shape of ``X``."""
        self.sample_shape_ = tuple(int(s) for s in np.shape(X)[1:])
        return self

    def transform(self, X: ArrayLike) -> NDArray[np.float64]:  # noqa: N803
        """Return ``X`` reshaped to (n, prod(sample_shape_))."""
        check_is_fitted(self, "sample_shape_")
        x = np.asarray(X, dtype=np.float64)
        if x.shape[1:] != self.sample_shape_:
            raise ValueError(f"samples have shape {x.shape[1:]!r}, expected {self.sample_shape_!r} as in fit")
        return x.reshape(x.shape[0], -1)
