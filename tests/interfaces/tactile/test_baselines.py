"""The "mlp" and "mdcm" baselines on small simulated sets (raw windows in, labels out)."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import train_test_split
from threadpoolctl import threadpool_limits

from interfaces.tactile import make_intent_classifier
from interfaces.tactile.baselines import CovarianceRidge, TaxelSeries
from interfaces.tactile.skin import grip_dataset


@pytest.fixture(autouse=True)
def _one_blas_thread():
    """Small matrices: BLAS threads only add contention on a shared machine."""
    with threadpool_limits(1):
        yield


@pytest.fixture(scope="module")
def split() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    X, y = grip_dataset(1)
    return tuple(train_test_split(X, y, test_size=0.2, stratify=y, random_state=0))


@pytest.mark.parametrize("method", ["mlp", "mdcm"])
def test_baseline_beats_chance(method: str, split: tuple[np.ndarray, ...]) -> None:
    X_tr, X_te, y_tr, y_te = split
    model = make_intent_classifier(method, random_state=0).fit(X_tr, y_tr)
    pred = model.predict(X_te)
    assert pred.shape == y_te.shape
    assert set(pred) <= set(range(5))
    # chance is 0.2 for five balanced classes; P(>= 16 of 40 right by chance) < 0.003
    assert np.mean(pred == y_te) >= 0.4


def test_mlp_is_seedable(split: tuple[np.ndarray, ...]) -> None:
    X_tr, X_te, y_tr, _ = split
    a = make_intent_classifier("mlp", random_state=4).fit(X_tr, y_tr).predict_proba(X_te)
    b = make_intent_classifier("mlp", random_state=4).fit(X_tr, y_tr).predict_proba(X_te)
    np.testing.assert_array_equal(a, b)


def test_mdcm_optional_search_runs_on_training_data_only(split: tuple[np.ndarray, ...]) -> None:
    from interfaces.tactile.baselines import MDCM_GRID, make_mdcm

    X_tr, X_te, y_tr, _ = split
    model = make_mdcm(random_state=0, grid={"cov__estimator": MDCM_GRID["cov__estimator"]})
    model.fit(X_tr[::2], y_tr[::2])
    search = model.named_steps["search"]
    assert search.best_params_["cov__estimator"] in {"lwf", "oas"}
    assert search.n_splits_ == 3
    assert clone(model).get_params()["search__cv"].random_state == 0
    assert model.predict(X_te).shape == (len(X_te),)


def test_mdcm_with_dead_taxels(split: tuple[np.ndarray, ...]) -> None:
    X_tr, X_te, y_tr, y_te = (np.array(a, copy=True) for a in split)
    dead_always = [(0, 0), (4, 2), (10, 4)]  # dead in training and at prediction
    for r, c in dead_always:
        X_tr[:, :, r, c] = 0.0
        X_te[:, :, r, c] = 0.0
    X_te[:, :, 7, 1] = 0.0  # dies only after calibration
    X_te[0] = 0.0  # a window with every taxel dead (hand off the handle, sensor unplugged)
    model = make_intent_classifier("mdcm", random_state=0).fit(X_tr, y_tr)
    series = model.named_steps["series"]
    assert series.keep_.sum() == 55 - len(dead_always)
    assert not series.keep_[[r * 5 + c for r, c in dead_always]].any()
    pred = model.predict(X_te)
    assert pred.shape == y_te.shape and set(pred) <= set(range(5))
    assert np.mean(pred[1:] == y_te[1:]) >= 0.4


def test_covariance_ridge_makes_zero_matrices_spd() -> None:
    covs = np.zeros((3, 4, 4))
    covs[0] = np.diag([2.0, 2.0, 2.0, 2.0])
    out = CovarianceRidge(reg=0.1).fit(covs).transform(np.zeros((1, 4, 4)))
    # scale = mean trace / p over training = (8 / 3) / 4
    np.testing.assert_allclose(out[0], 0.1 * (8 / 3 / 4) * np.eye(4))
    with pytest.raises(ValueError, match=r"reg must be > 0, got 0"):
        CovarianceRidge(reg=0).fit(covs)


def test_taxel_series_errors() -> None:
    with pytest.raises(ValueError, match=r"every taxel is constant"):
        TaxelSeries().fit(np.ones((4, 10, 11, 5)))
    with pytest.raises(ValueError, match=r"shape \(n, T, rows, cols\), got shape \(4, 10, 55\)"):
        TaxelSeries().fit(np.ones((4, 10, 55)))
    rng = np.random.default_rng(0)
    fitted = TaxelSeries().fit(rng.normal(size=(4, 10, 11, 5)))
    with pytest.raises(ValueError, match=r"windows have 50 taxels, expected 55"):
        fitted.transform(rng.normal(size=(4, 10, 10, 5)))
    bad = rng.normal(size=(4, 10, 11, 5))
    bad[1, 2, 3, 4] = np.nan
    with pytest.raises(ValueError, match=r"NaN or inf"):
        fitted.transform(bad)
