"""``make_intent_classifier``: build an unfitted intent classifier by method name.

Every estimator it returns takes RAW windows ``X`` of shape (n, T, 11, 5) and
int labels ``y`` 0..4 (:class:`interfaces.types.Intent` order), chooses its
hyperparameters by stratified cross-validation on the training data inside
``fit``, and offers ``predict`` (and, for the SVMs, ``decision_function``).

To add a method, add one line to :data:`BUILDERS`: the name and
``"module:function"`` of a builder ``function(random_state) -> estimator``.
The module is imported only when that method is asked for (so torch stays
unimported until someone builds ``"cnn"``).
"""

from __future__ import annotations

import importlib
from typing import Protocol

from sklearn.base import BaseEstimator
from sklearn.model_selection import GridSearchCV, StratifiedKFold
from sklearn.pipeline import Pipeline
from sklearn.svm import SVC

from interfaces.tactile.cksvm import CylindricalKernelSearchCV, SearchGrid
from interfaces.tactile.features import FeatureExtractor, Flattener, MapStandardizer

__all__ = ["BUILDERS", "CK_SVM_GRID", "RBF_SVM_GRID", "make_intent_classifier", "methods"]

#: The CK-SVM search grid (gamma as multiples of 1 / (n_features * var) of the standardised maps).
CK_SVM_GRID: SearchGrid = {
    "deltas": (0.5, 1.0, 2.0, 4.0),
    "gamma_factors": (0.1, 0.3, 1.0, 3.0),
    "Cs": (1.0, 10.0, 100.0),
}
#: The RBF-SVM search grid: the same gamma factors and Cs (no shifts, no delta).
RBF_SVM_GRID: dict[str, tuple[float, ...]] = {
    "gamma_factors": CK_SVM_GRID["gamma_factors"],
    "Cs": CK_SVM_GRID["Cs"],
}
_CV_FOLDS = 5
# Features of an 11 x 5 skin after extract_features: 4 maps. After per-map
# standardisation X.var() == 1, so "scale" gamma is 1 / _N_FEATURES exactly.
_N_FEATURES = 4 * 11 * 5


def build_ck_svm(random_state: int | None = None) -> Pipeline:
    """Features -> per-map standardisation -> CK-SVM with a (delta, gamma, C) search."""
    return Pipeline([
        ("features", FeatureExtractor()),
        ("scale", MapStandardizer()),
        ("svm", CylindricalKernelSearchCV(cv=_CV_FOLDS, random_state=random_state, **CK_SVM_GRID)),
    ])


def build_rbf_svm(random_state: int | None = None) -> Pipeline:
    """Features -> per-map standardisation -> flatten -> RBF-SVM with a (gamma, C) search."""
    grid = {
        "gamma": [f / _N_FEATURES for f in RBF_SVM_GRID["gamma_factors"]],
        "C": list(RBF_SVM_GRID["Cs"]),
    }
    search = GridSearchCV(
        SVC(kernel="rbf"),
        grid,
        cv=StratifiedKFold(_CV_FOLDS, shuffle=True, random_state=random_state),
        refit=True,
    )
    return Pipeline([
        ("features", FeatureExtractor()),
        ("scale", MapStandardizer()),
        ("flatten", Flattener()),
        ("svm", search),
    ])


#: Method name -> "module:function" of a builder ``function(random_state) -> estimator``.
BUILDERS: dict[str, str] = {
    "ck-svm": "interfaces.tactile.factory:build_ck_svm",
    "rbf-svm": "interfaces.tactile.factory:build_rbf_svm",
    "mlp": "interfaces.tactile.baselines:make_mlp",
    "mdcm": "interfaces.tactile.baselines:make_mdcm",
    "cnn": "interfaces.tactile.cnn:make_cnn",
    "cnn-circular": "interfaces.tactile.cnn:make_cnn_circular",  # ours, not the paper's
}


class _Builder(Protocol):
    def __call__(self, random_state: int | None = None) -> BaseEstimator: ...


def methods() -> tuple[str, ...]:
    """The valid method names, sorted."""
    return tuple(sorted(BUILDERS))


def make_intent_classifier(method: str, *, random_state: int | None = None) -> BaseEstimator:
    """An unfitted intent classifier on raw windows (n, T, 11, 5) and labels 0..4.

    Parameters
    ----------
    method : str
        One of :func:`methods` (``"ck-svm"``, ``"rbf-svm"``, and whatever
        other entries :data:`BUILDERS` holds).
    random_state : int, optional
        Seeds the cross-validation folds (and any randomness of the method).

    Raises
    ------
    ValueError
        If ``method`` is not a registered name (the message lists the valid ones).
    """
    try:
        target = BUILDERS[method]
    except (KeyError, TypeError) as exc:
        raise ValueError(f"unknown classifier method {method!r}; expected one of {', '.join(methods())}") from exc
    module_name, _, function_name = target.partition(":")
    builder: _Builder = getattr(importlib.import_module(module_name), function_name)
    return builder(random_state=random_state)
