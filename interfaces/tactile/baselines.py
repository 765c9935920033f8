"""The paper's non-kernel baselines on raw windows: ``"mlp"`` and ``"mdcm"``.

Both builders return an unfitted scikit-learn estimator that takes RAW windows
``X`` of shape (n, T, 11, 5) (pressures, any unit) and integer labels 0..4.
Whatever they tune is tuned on the training data only, inside ``fit``.

- ``"mlp"``: :class:`~interfaces.tactile.features.FeatureExtractor` ->
  flatten to (n, 4 * 11 * 5) -> then, inside a 3-fold stratified
  :class:`~sklearn.model_selection.GridSearchCV` over the L2 penalty
  ``alpha`` (:data:`MLP_GRID`):
  :class:`~sklearn.preprocessing.StandardScaler` ->
  :class:`~sklearn.neural_network.MLPClassifier` (one hidden layer of 64
  ReLU units, L-BFGS, at most 200 iterations; on 5 paper-style simulated
  participants L-BFGS scored 0.69 where Adam with early stopping on 10 % of
  the ~130 windows scored 0.38).
- ``"mdcm"``: minimum distance to the Riemannian class mean of covariance
  matrices (Barachant et al. 2012, as in the paper). Each window is a
  multichannel time series (n, channels, T), one channel per taxel. With
  T = 45 samples and 55 channels the sample covariance is singular, so each
  window's covariance uses Ledoit-Wolf shrinkage (its intensity estimated in
  closed form from the window) plus a ridge ``reg * s * I`` (``s`` the mean
  per-channel variance seen in training, ``reg = 1e-3``), then
  :class:`pyriemann.classification.MDM` with ``metric="riemann"``. Taxels that
  never change in any training window (dead or disconnected) are dropped in
  ``fit``; a taxel that dies only after calibration, or a window with no
  contact at all, is covered by the shrinkage and the ridge, so every window
  maps to a symmetric positive-definite matrix and classifies. A CV search
  over :data:`MDCM_GRID` is available (``make_mdcm(grid=MDCM_GRID)``) but off
  in the registered ``"mdcm"`` (see :func:`make_mdcm`).

Note: MDCM sees only how taxels co-vary within a window (covariance removes the
mean), so on a set whose patterns are constant in time plus white noise it is
at chance by construction.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.model_selection import GridSearchCV, StratifiedKFold
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from interfaces.tactile.features import FeatureExtractor, Flattener

__all__ = [
    "MDCM_GRID",
    "MLP_GRID",
    "CovarianceRidge",
    "TaxelSeries",
    "make_mdcm",
    "make_mlp",
]

#: Hyperparameter grid searched by ``"mlp"`` (keys of the inner pipeline).
MLP_GRID: dict[str, list[Any]] = {
    "mlp__alpha": [1e-3, 1e-1],
}

#: Optional grid for ``make_mdcm(grid=...)`` (not used by the registered ``"mdcm"``).
MDCM_GRID: dict[str, list[Any]] = {
    "cov__estimator": ["lwf", "oas"],
    "ridge__reg": [1e-3, 1e-1],
}

_CV_FOLDS = 3


def _cv(random_state: int | None) -> StratifiedKFold:
    return StratifiedKFold(n_splits=_CV_FOLDS, shuffle=True, random_state=random_state)


def make_mlp(*, random_state: int | None = None) -> Pipeline:
    """The ``"mlp"`` baseline: MLP on flattened, standardised feature maps.

    Parameters
    ----------
    random_state : int or None
        Seeds the network's initialisation and the CV folds.

    Returns
    -------
    Pipeline
        Unfitted; ``fit(X, y)`` with raw windows X (n, T, rows, cols).
    """
    mlp = MLPClassifier((64,), solver="lbfgs", max_iter=200, random_state=random_state)
    inner = Pipeline([("scale", StandardScaler()), ("mlp", mlp)])
    return Pipeline(
        [
            ("features", FeatureExtractor()),
            ("flatten", Flattener()),
            ("search", GridSearchCV(inner, MLP_GRID, cv=_cv(random_state), error_score="raise")),
        ]
    )


class TaxelSeries(TransformerMixin, BaseEstimator):
    """Raw windows (n, T, rows, cols) -> taxel time series (n, channels, T).

    ``fit`` keeps the taxels whose value changes within at least one training
    window (standard deviation over time above ``tol``); always-constant
    (dead) taxels carry no covariance information and would make every
    covariance singular.

    Parameters
    ----------
    tol : float
        A taxel counts as alive when its temporal std exceeds ``tol`` in some
        training window.

    Attributes
    ----------
    keep_ : ndarray of bool, shape (rows * cols,)
        Which taxels (row-major) are kept.
    """

    def __init__(self, tol: float = 1e-9) -> None:
        self.tol = tol

    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> TaxelSeries:
        series = self._series(X)
        alive = (series.std(axis=2) > self.tol).any(axis=0)
        if not alive.any():
            raise ValueError("every taxel is constant in every training window; nothing to classify")
        self.keep_ = alive
        return self

    def transform(self, X: ArrayLike) -> NDArray[np.float64]:
        check_is_fitted(self, "keep_")
        series = self._series(X)
        if series.shape[1] != self.keep_.size:
            raise ValueError(
                f"windows have {series.shape[1]} taxels, expected {self.keep_.size} as in fit"
            )
        return series[:, self.keep_, :]

    @staticmethod
    def _series(X: ArrayLike) -> NDArray[np.float64]:
        windows = np.asarray(X, dtype=np.float64)
        if windows.ndim != 4:
            raise ValueError(f"expected raw windows of shape (n, T, rows, cols), got shape {windows.shape!r}")
        if not np.isfinite(windows).all():
            raise ValueError("windows contain NaN or inf")
        n, t = windows.shape[:2]
        channels: NDArray[np.float64] = windows.reshape(n, t, -1).transpose(0, 2, 1)
        return channels


class CovarianceRidge(TransformerMixin, BaseEstimator):
    """Add a ridge ``reg * s * I`` to covariance matrices (n, p, p).

    ``s`` is the mean per-channel variance (trace / p) over the training
    matrices, so ``reg`` is relative to the data's scale; it falls back to 1
    when the training matrices are all zero.

    Parameters
    ----------
    reg : float
        Relative ridge, > 0.

    Attributes
    ----------
    scale_ : float
        ``s`` above.
    """

    def __init__(self, reg: float = 1e-3) -> None:
        self.reg = reg

    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> CovarianceRidge:
        if not self.reg > 0:
            raise ValueError(f"reg must be > 0, got {self.reg!r}")
        covs = np.asarray(X, dtype=np.float64)
        scale = float(np.trace(covs, axis1=1, axis2=2).mean() / covs.shape[1])
        self.scale_ = scale if scale > 0 else 1.0
        return self

    def transform(self, X: ArrayLike) -> NDArray[np.float64]:
        check_is_fitted(self, "scale_")
        covs = np.asarray(X, dtype=np.float64)
        return covs + self.reg * self.scale_ * np.eye(covs.shape[1])


def make_mdcm(*, random_state: int | None = None, grid: dict[str, list[Any]] | None = None) -> Pipeline:
    """The ``"mdcm"`` baseline: MDM on shrunk taxel covariances (pyRiemann).

    Parameters
    ----------
    random_state : int or None
        Seeds the CV folds of the optional search (MDM itself is deterministic).
    grid : dict or None
        A grid over the inner steps (``cov__estimator``, ``ridge__reg``), e.g.
        :data:`MDCM_GRID`, searched by 3-fold stratified CV. None (the
        registered default) fits Ledoit-Wolf shrinkage directly: its shrinkage
        intensity is estimated in closed form from each window, and the search
        multiplies the fit time by 7 (35 Riemannian means instead of 5).

    Returns
    -------
    Pipeline
        Unfitted; ``fit(X, y)`` with raw windows X (n, T, rows, cols).
    """
    from pyriemann.classification import MDM
    from pyriemann.estimation import Covariances

    inner = Pipeline(
        [
            ("cov", Covariances(estimator="lwf")),
            ("ridge", CovarianceRidge()),
            ("mdm", MDM(metric="riemann")),
        ]
    )
    if grid:
        inner = GridSearchCV(inner, grid, cv=_cv(random_state), error_score="raise")
    return Pipeline([("series", TaxelSeries()), ("search" if grid else "mdcm", inner)])
