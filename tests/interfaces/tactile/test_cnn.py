"""The CNN baseline (and our circular-padding variant): accuracy, determinism, the torch extra."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import train_test_split
from threadpoolctl import threadpool_limits

from interfaces.errors import OptionalDependencyError
from interfaces.tactile import make_intent_classifier
from interfaces.tactile.cnn import TactileCNN
from interfaces.tactile.skin import grip_dataset

#: torch is the `cnn` extra; the Python 3.10 run has none (PyPI has only a multi-GB CUDA build there).
needs_torch = pytest.mark.skipif(
    importlib.util.find_spec("torch") is None,
    reason="torch not installed (the cnn extra; no CPU wheel for this Python)",
)


@pytest.fixture(autouse=True)
def _one_blas_thread():
    """Small matrices: BLAS threads only add contention on a shared machine."""
    with threadpool_limits(1):
        yield


@pytest.fixture(scope="module")
def split() -> tuple[np.ndarray, ...]:
    X, y = grip_dataset(1)
    return tuple(train_test_split(X, y, test_size=0.2, stratify=y, random_state=1))


def _fast(model, **params):  # fewer epochs keeps the tests quick
    return model.set_params(**{f"cnn__{k}": v for k, v in params.items()})


@needs_torch
@pytest.mark.parametrize("method", ["cnn", "cnn-circular"])
def test_cnn_beats_chance(method: str, split: tuple[np.ndarray, ...]) -> None:
    X_tr, X_te, y_tr, y_te = split
    model = _fast(make_intent_classifier(method, random_state=0), max_epochs=60).fit(X_tr, y_tr)
    cnn = model.named_steps["cnn"]
    assert cnn.weight_decay_ in cnn.weight_decays
    assert 1 <= cnn.n_epochs_ <= 60
    proba = model.predict_proba(X_te)
    assert proba.shape == (len(y_te), 5)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, rtol=1e-5)
    assert np.mean(model.predict(X_te) == y_te) >= 0.4  # chance 0.2, 40 windows


@needs_torch
def test_cnn_is_deterministic_for_a_seed(split: tuple[np.ndarray, ...]) -> None:
    X_tr, X_te, y_tr, _ = split
    base = _fast(make_intent_classifier("cnn", random_state=7), max_epochs=25, weight_decays=(1e-3,))
    first = clone(base).fit(X_tr, y_tr)
    second = clone(base).fit(X_tr, y_tr)
    np.testing.assert_array_equal(first.predict(X_te), second.predict(X_te))
    np.testing.assert_array_equal(first.predict_proba(X_te), second.predict_proba(X_te))
    other = _fast(make_intent_classifier("cnn", random_state=8), max_epochs=25, weight_decays=(1e-3,))
    assert not np.array_equal(other.fit(X_tr, y_tr).predict_proba(X_te), first.predict_proba(X_te))


@needs_torch
def test_fit_leaves_global_torch_state_alone(split: tuple[np.ndarray, ...]) -> None:
    import torch

    X_tr, _, y_tr, _ = split
    threads = torch.get_num_threads()
    state = torch.random.get_rng_state()
    _fast(make_intent_classifier("cnn", random_state=0), max_epochs=2, weight_decays=(1e-3,)).fit(X_tr, y_tr)
    assert torch.get_num_threads() == threads
    assert torch.equal(torch.random.get_rng_state(), state)


@needs_torch
def test_circular_padding_wraps_rows_only() -> None:
    import torch

    from interfaces.tactile.cnn import _build_net

    net = _build_net((1, 11, 5), 5, 1, 0.0, circular=True)
    x = torch.arange(55, dtype=torch.float32).reshape(1, 1, 11, 5)
    padded = net[1](net[0](x))  # the first conv's padding: circular rows, then zero columns
    assert padded.shape == (1, 1, 13, 7)
    torch.testing.assert_close(padded[0, 0, 0, 1:-1], x[0, 0, -1])  # row above row 0 is row 10
    torch.testing.assert_close(padded[0, 0, -1, 1:-1], x[0, 0, 0])
    assert torch.all(padded[0, 0, :, 0] == 0) and torch.all(padded[0, 0, :, -1] == 0)


@needs_torch
def test_cnn_input_errors() -> None:
    with pytest.raises(ValueError, match=r"feature maps of shape \(n, C, rows, cols\), got shape \(3, 55\)"):
        TactileCNN().fit(np.zeros((3, 55)), np.arange(3))
    with pytest.raises(ValueError, match=r"need at least two classes"):
        TactileCNN().fit(np.zeros((3, 4, 11, 5)), np.zeros(3))


def test_without_torch_cnn_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "torch", None)  # makes `import torch` raise ImportError
    with pytest.raises(OptionalDependencyError, match=r'pip install "tacnav\[cnn\]"'):
        make_intent_classifier("cnn")


@needs_torch
def test_shift_augmentation_is_a_row_roll_per_sample() -> None:
    import torch

    from interfaces.tactile.cnn import _roll_rows

    x = np.random.default_rng(0).normal(size=(3, 4, 11, 5)).astype(np.float32)
    shifts = [2, -1, 0]
    got = _roll_rows(torch.from_numpy(x), torch.tensor(shifts)).numpy()
    for i, s in enumerate(shifts):
        np.testing.assert_array_equal(got[i], np.roll(x[i], s, axis=1))
