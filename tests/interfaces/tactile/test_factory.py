"""make_intent_classifier: the registry, raw-window estimators, and what the kernel buys."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from sklearn.base import clone

from interfaces.tactile import factory
from interfaces.tactile.factory import make_intent_classifier, methods
from interfaces.tactile.skin import DEFAULT_SKIN, paper_dataset


def test_unknown_method_lists_the_valid_ones() -> None:
    assert {"ck-svm", "rbf-svm"} <= set(methods())
    valid = ", ".join(sorted(factory.BUILDERS))
    with pytest.raises(ValueError, match=rf"unknown classifier method 'svm'; expected one of {valid}$"):
        make_intent_classifier("svm")


def test_registry_is_one_line_to_extend(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(factory.BUILDERS, "rbf-again", "interfaces.tactile.factory:build_rbf_svm")
    assert "rbf-again" in methods()
    assert make_intent_classifier("rbf-again", random_state=1).get_params()["svm__cv"].random_state == 1
    with pytest.raises(ValueError, match=r"expected one of .*rbf-again, rbf-svm"):
        make_intent_classifier("nope")


@pytest.mark.parametrize("method", ["ck-svm", "rbf-svm"])
def test_raw_windows_in_labels_out(method: str) -> None:
    X, y = paper_dataset(0)
    est = make_intent_classifier(method, random_state=0)
    clone(est)  # unfitted and clonable
    est.fit(X[::2], y[::2])
    pred = est.predict(X[1::2])
    assert pred.shape == (100,)
    assert set(pred.tolist()) <= {0, 1, 2, 3, 4}
    assert est.decision_function(X[1::2]).shape == (100, 5)
    assert np.mean(pred == y[1::2]) > 0.5  # far above chance (0.2)


def test_the_cylindrical_kernel_survives_a_rotation_that_rbf_does_not() -> None:
    """Train on unrotated windows, test on windows turned by two rows."""
    unrotated = dataclasses.replace(DEFAULT_SKIN, paper_max_shift_rows=0)
    X, y = paper_dataset(1, unrotated)
    X_test, y_test = paper_dataset(2, unrotated)
    X_test = np.roll(X_test, 2, axis=2)
    accuracy = {}
    for method in ("ck-svm", "rbf-svm"):
        est = make_intent_classifier(method, random_state=0).fit(X, y)
        accuracy[method] = float(np.mean(est.predict(X_test) == y_test))
    # The search picks delta on unrotated data, so the penalty Lambda(2) still costs something.
    assert accuracy["ck-svm"] > 0.5
    assert accuracy["ck-svm"] > accuracy["rbf-svm"] + 0.3, accuracy
