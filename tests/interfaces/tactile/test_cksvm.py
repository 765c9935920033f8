"""CK-SVM: scikit-learn's estimator contract, the search, and what prediction keeps."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, StratifiedKFold
from sklearn.pipeline import Pipeline
from sklearn.svm import SVC
from sklearn.utils.estimator_checks import parametrize_with_checks

from interfaces.tactile.cksvm import CylindricalKernelSearchCV, CylindricalKernelSVC
from interfaces.tactile.features import FeatureExtractor, MapStandardizer
from interfaces.tactile.kernel import cylindrical_kernel
from interfaces.tactile.skin import paper_dataset


@parametrize_with_checks([CylindricalKernelSVC(), CylindricalKernelSVC(psd="clip", delta=0.5)])
def test_sklearn_estimator_checks(estimator, check) -> None:  # type: ignore[no-untyped-def]
    # 2-D inputs of the checks are read as one map with every feature a row (map_shape default).
    check(estimator)


@pytest.fixture(scope="module")
def maps() -> tuple[np.ndarray, np.ndarray]:
    X, y = paper_dataset(0)
    features = Pipeline([("f", FeatureExtractor()), ("s", MapStandardizer())])
    return features.fit_transform(X), y


def test_contract(maps: tuple[np.ndarray, np.ndarray]) -> None:
    X, y = maps
    est = CylindricalKernelSVC(C=10.0, gamma=0.002, delta=1.0)
    assert clone(est).get_params() == est.get_params()
    assert est.set_params(C=3.0) is est and est.C == 3.0
    assert est.fit(X[::2], y[::2]) is est
    assert est.classes_.tolist() == [0, 1, 2, 3, 4]
    assert est.decision_function(X[1::2]).shape == (100, 5)
    assert est.predict(X[1::2]).shape == (100,)
    assert est.support_maps_.shape == (est.support_.size, 4, 11, 5)
    assert est.support_.size < 100
    assert np.isfinite(est.min_eigenvalue_)


def test_support_vectors_suffice(maps: tuple[np.ndarray, np.ndarray]) -> None:
    """Predictions from the SV maps equal an SVC given the full test-by-train kernel."""
    X, y = maps
    train, test = X[::2], X[1::2]
    est = CylindricalKernelSVC(C=10.0, gamma=0.002, delta=1.0).fit(train, y[::2])
    reference = SVC(kernel="precomputed", C=10.0).fit(cylindrical_kernel(train, train, 0.002, 1.0), y[::2])
    full = cylindrical_kernel(test, train, 0.002, 1.0)
    np.testing.assert_array_equal(est.predict(test), reference.predict(full))
    np.testing.assert_allclose(est.decision_function(test), reference.decision_function(full), rtol=1e-6, atol=1e-9)


def test_psd_clip_fits_and_predicts_on_the_clipped_gram(maps: tuple[np.ndarray, np.ndarray]) -> None:
    """With psd="clip" the SVC sees V max(w, 0) V^T, and test rows are projected onto V_+ V_+^T."""
    X, y = maps
    (train, y_train), test, gamma, delta = (X[::2], y[::2]), X[1::2], 0.0005, 1.0
    gram = cylindrical_kernel(train, train, gamma, delta)
    w, v = np.linalg.eigh(0.5 * (gram + gram.T))
    assert w[0] < -1e-6  # the paper's kernel is indefinite here: clipping changes something
    keep = v[:, w > 0]
    clipped, projection = (keep * w[w > 0]) @ keep.T, keep @ keep.T
    assert np.linalg.eigvalsh(clipped)[0] > -1e-9
    reference = SVC(kernel="precomputed", C=10.0).fit(clipped, y_train)
    test_rows = cylindrical_kernel(test, train, gamma, delta) @ projection

    est = CylindricalKernelSVC(C=10.0, gamma=gamma, delta=delta, psd="clip").fit(train, y_train)
    assert est.min_eigenvalue_ == pytest.approx(w[0], rel=1e-6)
    np.testing.assert_allclose(
        est.decision_function(test), reference.decision_function(test_rows), rtol=1e-6, atol=1e-8
    )
    np.testing.assert_array_equal(est.predict(test), reference.predict(test_rows))
    # ... and that is not what the unclipped kernel gives.
    plain = CylindricalKernelSVC(C=10.0, gamma=gamma, delta=delta).fit(train, y_train)
    assert np.abs(plain.decision_function(test) - est.decision_function(test)).max() > 0.5


def test_in_pipeline_and_gridsearch(maps: tuple[np.ndarray, np.ndarray]) -> None:
    X, y = maps
    pipe = Pipeline([("scale", MapStandardizer()), ("svm", CylindricalKernelSVC(gamma=0.002))])
    search = GridSearchCV(pipe, {"svm__delta": [0.5, 2.0]}, cv=3).fit(X[::2], y[::2])
    assert search.best_params_["svm__delta"] in (0.5, 2.0)
    assert search.score(X[1::2], y[1::2]) > 0.5


def test_search_equals_gridsearchcv(maps: tuple[np.ndarray, np.ndarray]) -> None:
    """The tensor-reusing search scores each candidate exactly as GridSearchCV would."""
    X, y = maps
    X, y = X[::2], y[::2]
    scale = 1.0 / (X[0].size * X.var())
    ours = CylindricalKernelSearchCV(deltas=(0.5, 2.0), gamma_factors=(0.3, 1.0), Cs=(1.0, 10.0), cv=3,
                                     random_state=7).fit(X, y)
    grid = {"delta": [0.5, 2.0], "gamma": [0.3 * scale, 1.0 * scale], "C": [1.0, 10.0]}
    theirs = GridSearchCV(CylindricalKernelSVC(), grid, cv=StratifiedKFold(3, shuffle=True, random_state=7)).fit(X, y)
    key = lambda p: (p["delta"], round(p["gamma"] / scale, 6), p["C"])  # noqa: E731
    ours_scores = {
        key(p): s for p, s in zip(ours.cv_results_["params"], ours.cv_results_["mean_test_score"], strict=True)
    }
    theirs_scores = {
        key(p): s for p, s in zip(theirs.cv_results_["params"], theirs.cv_results_["mean_test_score"], strict=True)
    }
    assert ours_scores.keys() == theirs_scores.keys()
    for k, v in ours_scores.items():
        assert v == pytest.approx(theirs_scores[k]), k
    assert ours.best_score_ == pytest.approx(theirs.best_score_)
    assert ours.decision_function(X).shape == (100, 5)


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"psd": "nope"}, r"psd must be one of \('none', 'clip'\), got 'nope'"),
        ({"gamma": "auto"}, r"gamma must be a positive number or 'scale', got 'auto'"),
        ({"gamma": -1.0}, r"gamma must be a positive number or 'scale', got -1\.0"),
        ({"delta": 0.0}, r"delta must be a positive finite number, got 0\.0"),
        ({"map_shape": (2, 2, 2)}, r"map_shape \(2, 2, 2\) does not hold 6 features per sample"),
    ],
)
def test_bad_params(params: dict, match: str) -> None:
    X = np.random.default_rng(0).normal(size=(10, 6))
    with pytest.raises(ValueError, match=match):
        CylindricalKernelSVC(**params).fit(X, np.arange(10) % 2)


def test_wrong_map_shape_at_predict(maps: tuple[np.ndarray, np.ndarray]) -> None:
    X, y = maps
    est = CylindricalKernelSVC().fit(X[:50], y[:50])
    with pytest.raises(ValueError, match=r"X maps have shape \(4, 10, 5\), expected \(4, 11, 5\)"):
        est.predict(X[:2, :, :10])
