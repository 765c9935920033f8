"""The Cylindrical Kernel SVM (CK-SVM) and its in-fit hyperparameter search.

:class:`CylindricalKernelSVC` wraps ``sklearn.svm.SVC(kernel="precomputed")``
with the cylindrical kernel of :mod:`interfaces.tactile.kernel`.
:class:`CylindricalKernelSearchCV` chooses (delta, gamma, C) by stratified
cross-validation on the training data only; it computes the per-shift distance
tensor once and reuses it for the whole grid.

Outputs: ``predict`` and ``decision_function`` (one-vs-rest shaped scores,
``SVC``'s ``decision_function_shape="ovr"``). There is no ``predict_proba``:
Platt scaling (``SVC(probability=True)``) costs an internal 5-fold fit.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any, TypedDict

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold
from sklearn.svm import SVC
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from interfaces.compat import Self
from interfaces.tactile.kernel import cylindrical_distances, min_over_shifts, shift_penalty, shifted_sq_distances

__all__ = ["CylindricalKernelSVC", "CylindricalKernelSearchCV", "SearchGrid"]

log = logging.getLogger(__name__)

_PSD_MODES = ("none", "clip")
_TENSOR_BYTES = 512 * 2**20


def _clip_psd(gram: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Clip a symmetric Gram's negative eigenvalues.

    Returns the clipped Gram ``V diag(max(w, 0)) V^T`` and the projection
    ``P = V_+ V_+^T`` onto its positive eigenspace; ``K_clip = K @ P``, so a
    test kernel row ``k`` is treated alike as ``k @ P``.
    """
    w, v = np.linalg.eigh(gram)
    keep = w > 0
    vp = v[:, keep]
    return (vp * w[keep]) @ vp.T, vp @ vp.T


def _scale_gamma(maps: NDArray[np.float64]) -> float:
    """scikit-learn's ``gamma="scale"``: 1 / (n_features * X.var()), 1 when the variance is 0."""
    var = float(maps.var())
    return 1.0 / (maps[0].size * var) if var > 0 else 1.0


class SearchGrid(TypedDict):
    """A :class:`CylindricalKernelSearchCV` grid, passed as ``**grid``."""

    deltas: tuple[float, ...]
    gamma_factors: tuple[float, ...]
    Cs: tuple[float, ...]


class CylindricalKernelSVC(ClassifierMixin, BaseEstimator):
    """SVM classifier with the cylindrical kernel K = exp(-gamma * d_C) on feature maps.

    Parameters
    ----------
    C : float, default 1.0
        SVM regularisation (``SVC(C=...)``).
    gamma : float or "scale", default "scale"
        Kernel width; ``"scale"`` is ``1 / (n_features * X.var())`` on the
        training maps, as in scikit-learn.
    delta : float, default 1.0
        Shift-penalty scale of Lambda(s) = exp(min(s, k-s)/delta) - 1.
    psd : {"none", "clip"}, default "none"
        ``"none"`` is the paper's kernel (indefinite in general).
        ``"clip"`` clips the training Gram's negative eigenvalues and projects
        test kernel rows onto the same positive eigenspace; prediction then
        needs every training map, not only the support vectors.
    map_shape : tuple of 3 ints, optional
        How a 2-D input (n, n_features) is read as maps (n, C, k, m). Default
        for 2-D input: ``(1, n_features, 1)`` (one map, every feature a row).
        4-D input (n, C, k, m) is used as it is.
    class_weight : dict, "balanced" or None
        Passed to ``SVC``.
    decision_function_shape : {"ovr", "ovo"}, default "ovr"
        Passed to ``SVC``: ``"ovo"`` gives the raw pairwise decision values
        (n, n_classes * (n_classes - 1) / 2) in libsvm's pair order.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    svc_ : sklearn.svm.SVC
        The fitted SVC on the precomputed Gram.
    gamma_ : float
        The kernel width used.
    support_ : ndarray of int
        Indices of the support vectors in the training set.
    support_maps_ : ndarray of shape (n_SV, C, k, m)
        The support vectors' maps (all prediction needs when ``psd="none"``).
    min_eigenvalue_ : float
        Smallest eigenvalue of the training Gram (negative: not PSD).
    n_features_in_ : int
    """

    def __init__(
        self,
        C: float = 1.0,  # noqa: N803 (sklearn's name)
        gamma: float | str = "scale",
        delta: float = 1.0,
        psd: str = "none",
        map_shape: tuple[int, int, int] | None = None,
        class_weight: dict[int | str, float] | str | None = None,
        decision_function_shape: str = "ovr",
    ) -> None:
        self.C = C
        self.gamma = gamma
        self.delta = delta
        self.psd = psd
        self.map_shape = map_shape
        self.class_weight = class_weight
        self.decision_function_shape = decision_function_shape

    # -- input -------------------------------------------------------------

    def _as_maps(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        if x.ndim == 4:
            return x
        if x.ndim != 2:
            raise ValueError(f"X must have shape (n, C, k, m) or (n, n_features), got shape {x.shape!r}")
        shape = (1, x.shape[1], 1) if self.map_shape is None else tuple(self.map_shape)
        if len(shape) != 3 or int(np.prod(shape)) != x.shape[1]:
            raise ValueError(f"map_shape {self.map_shape!r} does not hold {x.shape[1]} features per sample")
        return x.reshape((x.shape[0], *shape))

    def _check_params(self) -> None:
        if self.psd not in _PSD_MODES:
            raise ValueError(f"psd must be one of {_PSD_MODES!r}, got {self.psd!r}")
        shift_penalty(1, self.delta)
        if not (isinstance(self.gamma, str) and self.gamma == "scale"):
            try:
                ok = np.isfinite(float(self.gamma)) and float(self.gamma) > 0
            except (TypeError, ValueError) as exc:
                raise ValueError(f"gamma must be a positive number or 'scale', got {self.gamma!r}") from exc
            if not ok:
                raise ValueError(f"gamma must be a positive number or 'scale', got {self.gamma!r}")

    # -- fit / predict -----------------------------------------------------

    def fit(self, X: ArrayLike, y: ArrayLike) -> Self:  # noqa: N803
        """Fit on maps X (n, C, k, m) (or (n, n_features), see ``map_shape``) and labels y (n,)."""
        self._check_params()
        x, y_arr = validate_data(self, X, y, allow_nd=True, dtype=np.float64)
        check_classification_targets(y_arr)
        maps = self._as_maps(x)
        self.gamma_ = _scale_gamma(maps) if isinstance(self.gamma, str) else float(self.gamma)
        dist = min_over_shifts(shifted_sq_distances(maps, maps), self.delta)
        dist = 0.5 * (dist + dist.T)
        np.fill_diagonal(dist, 0.0)
        gram = np.exp(-self.gamma_ * dist)
        self.min_eigenvalue_ = float(np.linalg.eigvalsh(gram)[0])
        if self.psd == "clip":
            gram, projection = _clip_psd(gram)
        self.svc_ = SVC(
            kernel="precomputed", C=self.C, class_weight=self.class_weight,
            decision_function_shape=self.decision_function_shape,
        ).fit(gram, y_arr)
        self.classes_ = self.svc_.classes_
        self.support_ = self.svc_.support_
        self.n_train_ = maps.shape[0]
        self.support_maps_ = maps[self.support_]
        if self.psd == "clip":
            self.train_maps_ = maps
            self.projection_ = projection[:, self.support_]  # (n_train, n_SV)
        log.debug("CK-SVM fit: n=%d, n_SV=%d, min eigenvalue %.3g", maps.shape[0], self.support_.size,
                  self.min_eigenvalue_)
        return self

    def _test_gram(self, X: ArrayLike) -> NDArray[np.float64]:  # noqa: N803
        """(n_test, n_train) kernel with only the support vectors' columns filled (libsvm reads only those)."""
        check_is_fitted(self, "svc_")
        x = validate_data(self, X, reset=False, allow_nd=True, dtype=np.float64)
        maps = self._as_maps(x)
        if maps.shape[1:] != self.support_maps_.shape[1:]:
            raise ValueError(
                f"X maps have shape {maps.shape[1:]!r}, expected {self.support_maps_.shape[1:]!r} as in fit"
            )
        full = np.zeros((maps.shape[0], self.n_train_))
        if self.psd == "clip":
            k = np.exp(-self.gamma_ * min_over_shifts(shifted_sq_distances(maps, self.train_maps_), self.delta))
            full[:, self.support_] = k @ self.projection_
        else:
            dist = min_over_shifts(shifted_sq_distances(maps, self.support_maps_), self.delta)
            full[:, self.support_] = np.exp(-self.gamma_ * dist)
        return full

    def predict(self, X: ArrayLike) -> NDArray[Any]:  # noqa: N803
        """Predicted class per sample, shape (n,)."""
        gram = self._test_gram(X)
        labels: NDArray[Any] = self.svc_.predict(gram)
        return labels

    def decision_function(self, X: ArrayLike) -> NDArray[np.float64]:  # noqa: N803
        """SVC decision values: (n, n_classes) one-vs-rest shaped (or pairwise with
        ``decision_function_shape="ovo"``), or (n,) for two classes."""
        gram = self._test_gram(X)
        values: NDArray[np.float64] = self.svc_.decision_function(gram)
        return values


class CylindricalKernelSearchCV(ClassifierMixin, BaseEstimator):
    """CK-SVM whose (delta, gamma, C) are chosen by stratified k-fold CV inside ``fit``.

    The per-shift squared distances of all training maps are computed once;
    each delta is a min over that tensor, each gamma an ``exp``, and each fold
    slices the Gram, so the grid costs only SVC fits.

    Parameters
    ----------
    deltas : sequence of float
    gamma_factors : sequence of float
        Multiples of the ``"scale"`` width ``1 / (n_features * X.var())``.
    Cs : sequence of float
    cv : int, default 5
        Stratified folds (shuffled with ``random_state``).
    psd : {"none", "clip"}
        As :class:`CylindricalKernelSVC` (applied in every fold too).
    random_state : int or None
    decision_function_shape : {"ovr", "ovo"}
        Of the refitted best estimator (see :class:`CylindricalKernelSVC`).

    Attributes
    ----------
    best_params_ : dict
        ``{"C", "gamma", "delta"}`` with the absolute gamma.
    best_score_ : float
        Mean CV accuracy of the best candidate.
    cv_results_ : dict
        ``params`` (list of dicts), ``mean_test_score``, ``std_test_score``.
    best_estimator_ : CylindricalKernelSVC
        Refitted on all training data.
    classes_ : ndarray
    """

    def __init__(
        self,
        deltas: Sequence[float] = (0.5, 1.0, 2.0, 4.0),
        gamma_factors: Sequence[float] = (0.1, 0.3, 1.0, 3.0),
        Cs: Sequence[float] = (1.0, 10.0, 100.0),  # noqa: N803
        cv: int = 5,
        psd: str = "none",
        random_state: int | None = None,
        decision_function_shape: str = "ovr",
    ) -> None:
        self.deltas = deltas
        self.gamma_factors = gamma_factors
        self.Cs = Cs
        self.cv = cv
        self.psd = psd
        self.random_state = random_state
        self.decision_function_shape = decision_function_shape

    def fit(self, X: ArrayLike, y: ArrayLike, groups: ArrayLike | None = None) -> Self:  # noqa: N803
        """Search on maps X (n, C, k, m), labels y (n,); refit the best on all of X.

        ``groups`` (n,), optional: samples of one group (e.g. the windows cut
        from one recording) stay in the same fold (``StratifiedGroupKFold``),
        so overlapping windows cannot inflate the scores.
        """
        if self.psd not in _PSD_MODES:
            raise ValueError(f"psd must be one of {_PSD_MODES!r}, got {self.psd!r}")
        x, y_arr = validate_data(self, X, y, allow_nd=True, dtype=np.float64)
        check_classification_targets(y_arr)
        if x.ndim != 4:
            raise ValueError(f"X must have shape (n, C, k, m), got shape {x.shape!r}")
        k, n = x.shape[2], x.shape[0]
        # The per-shift tensor (8 k n^2 bytes) is reused for every delta; for a
        # very large pooled set, recompute per delta instead.
        sq = shifted_sq_distances(x, x) if 8 * k * n * n <= _TENSOR_BYTES else None
        scale = _scale_gamma(x)
        if groups is None:
            folds = list(StratifiedKFold(self.cv, shuffle=True, random_state=self.random_state).split(x, y_arr))
        else:
            splitter = StratifiedGroupKFold(self.cv, shuffle=True, random_state=self.random_state)
            folds = list(splitter.split(x, y_arr, np.asarray(groups)))
        params: list[dict[str, float]] = []
        scores: list[list[float]] = []
        for delta in self.deltas:
            dist = min_over_shifts(sq, delta) if sq is not None else cylindrical_distances(x, x, delta)
            dist = 0.5 * (dist + dist.T)
            np.fill_diagonal(dist, 0.0)
            for factor in self.gamma_factors:
                gamma = factor * scale
                gram = np.exp(-gamma * dist)
                per_c: list[list[float]] = [[] for _ in self.Cs]
                for train, test in folds:
                    k_train = gram[np.ix_(train, train)]
                    k_test = gram[np.ix_(test, train)]
                    if self.psd == "clip":
                        k_train, projection = _clip_psd(k_train)
                        k_test = k_test @ projection
                    for c_index, c in enumerate(self.Cs):
                        svc = SVC(kernel="precomputed", C=c).fit(k_train, y_arr[train])
                        per_c[c_index].append(float(np.mean(svc.predict(k_test) == y_arr[test])))
                for c, fold_scores in zip(self.Cs, per_c, strict=True):
                    params.append({"C": float(c), "gamma": float(gamma), "delta": float(delta)})
                    scores.append(fold_scores)
        mean = np.array([np.mean(s) for s in scores])
        best = int(np.argmax(mean))
        self.cv_results_ = {"params": params, "mean_test_score": mean,
                            "std_test_score": np.array([np.std(s) for s in scores])}
        self.best_params_ = params[best]
        self.best_score_ = float(mean[best])
        self.best_estimator_ = CylindricalKernelSVC(
            C=self.best_params_["C"], gamma=self.best_params_["gamma"], delta=self.best_params_["delta"],
            psd=self.psd, decision_function_shape=self.decision_function_shape,
        ).fit(x, y_arr)
        self.classes_ = self.best_estimator_.classes_
        log.info("CK-SVM search: best %s, CV accuracy %.3f", self.best_params_, self.best_score_)
        return self

    def predict(self, X: ArrayLike) -> NDArray[Any]:  # noqa: N803
        """Predicted class per sample, shape (n,)."""
        check_is_fitted(self, "best_estimator_")
        return self.best_estimator_.predict(X)

    def decision_function(self, X: ArrayLike) -> NDArray[np.float64]:  # noqa: N803
        """Decision values of the refitted best CK-SVM, shape (n, n_classes)."""
        check_is_fitted(self, "best_estimator_")
        return self.best_estimator_.decision_function(X)
