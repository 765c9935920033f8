"""The paper's CNN baseline (``"cnn"``) and our cylindrical variant (``"cnn-circular"``).

A small convolutional network in torch on the (4, 11, 5) feature maps, on the
CPU, wrapped as a scikit-learn classifier (:class:`TactileCNN`). torch is the
optional extra ``cnn`` and is imported inside :meth:`TactileCNN.fit`; without
it, :func:`make_cnn` raises :class:`~interfaces.errors.OptionalDependencyError`
saying how to install it.

Network: two 3 x 3 convolutions (``channels`` and ``2 * channels`` filters,
ReLU), a dropout, then a linear layer over the flattened maps to the classes.
It keeps the absolute position of each activation, like the paper's CNN.

Training: Adam with weight decay, cross-entropy, mini-batches, on maps
standardised per map by :class:`~interfaces.tactile.features.MapStandardizer`
(fitted on the training windows) in the pipeline. A stratified ``validation_fraction`` of the training data is held
out; training stops after ``patience`` epochs without a lower validation
loss and the weights of the best epoch are kept (early stopping is how the
number of epochs is chosen, on the training data only; k-fold CV would
multiply the training time by k). With several ``weight_decays`` the one with
the lowest validation loss on the same split wins (:data:`CNN_GRID`).

Determinism: with an integer ``random_state`` the initial weights, the
validation split, the batch order and dropout come from that seed; the global
torch RNG is forked and restored and training runs on one thread, so two fits
with the same seed give identical predictions.

``"cnn-circular"`` (ours, not the paper's) carries the CK-SVM's two
cylindrical ideas into the CNN: ``circular=True`` pads rows circularly (the
neighbour across the seam, as the kernel's row shift wraps) and columns with
zeros (the handle's ends do not wrap); ``shift_augment=2`` rolls every
training batch by a random -2..2 rows (tolerance to small rotations of the
grip, as the kernel's min over shifts with a growing penalty). See
``docs/evaluation.md`` for the measurement that keeps it.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.model_selection import train_test_split
from sklearn.pipeline import Pipeline
from sklearn.utils.multiclass import unique_labels
from sklearn.utils.validation import check_is_fitted

from interfaces.errors import OptionalDependencyError
from interfaces.tactile.features import FeatureExtractor, MapStandardizer

__all__ = ["CNN_GRID", "TactileCNN", "make_cnn", "make_cnn_circular", "require_torch"]

#: Weight decays compared on the validation split inside ``fit``. One: choosing
#: between 1e-4 and 1e-2 changed accuracy by about 0.01 and doubled the time.
CNN_GRID: tuple[float, ...] = (1e-3,)

_INSTALL_HINT = 'the "cnn" classifier needs torch; install it with: pip install "tacnav[cnn]"'


def require_torch() -> None:
    """Import torch, or raise :class:`OptionalDependencyError` saying how to install it."""
    try:
        import torch  # noqa: F401
    except ImportError as exc:
        raise OptionalDependencyError(_INSTALL_HINT) from exc


class TactileCNN(ClassifierMixin, BaseEstimator):
    """A small CNN classifier on feature maps (n, C, k, m).

    Parameters
    ----------
    channels : int
        Filters of the first convolution (the second has twice as many).
    dropout : float
        Dropout probability before the linear layer.
    learning_rate : float
        Adam's learning rate.
    weight_decays : tuple of float
        Candidate weight decays; the one with the lowest validation loss wins.
    batch_size : int
        Mini-batch size.
    max_epochs : int
        Upper bound on training epochs per candidate.
    patience : int
        Epochs without a lower validation loss before stopping.
    validation_fraction : float
        Stratified share of the training data held out for early stopping.
    circular : bool
        Pad rows circularly (ours); False pads both axes with zeros (paper).
    shift_augment : int
        Ours: roll each training batch's maps by a random whole number of rows
        in ``-shift_augment .. shift_augment`` (0 = off). Because the feature
        maps are per-taxel (and the gradient wraps), this is exactly the maps
        of the window rotated around the cylinder.
    random_state : int or None
        Seed; None draws one at fit time (not reproducible).

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    weight_decay_ : float
        The chosen weight decay.
    n_epochs_ : int
        Epoch (1-based) whose weights were kept.
    best_val_loss_ : float
        Validation cross-entropy of those weights.
    """

    def __init__(
        self,
        channels: int = 16,
        dropout: float = 0.3,
        learning_rate: float = 3e-3,
        weight_decays: tuple[float, ...] = CNN_GRID,
        batch_size: int = 64,
        max_epochs: int = 100,
        patience: int = 10,
        validation_fraction: float = 0.2,
        circular: bool = False,
        shift_augment: int = 0,
        random_state: int | None = None,
    ) -> None:
        self.channels = channels
        self.dropout = dropout
        self.learning_rate = learning_rate
        self.weight_decays = weight_decays
        self.batch_size = batch_size
        self.max_epochs = max_epochs
        self.patience = patience
        self.validation_fraction = validation_fraction
        self.circular = circular
        self.shift_augment = shift_augment
        self.random_state = random_state

    # -- scikit-learn API -------------------------------------------------
    def fit(self, X: ArrayLike, y: ArrayLike) -> TactileCNN:
        """Train on feature maps X (n, C, k, m) and labels y (n,)."""
        require_torch()
        import torch

        maps = _check_maps(X)
        labels = np.asarray(y)
        if labels.shape != (len(maps),):
            raise ValueError(f"y has shape {labels.shape!r}, expected ({len(maps)},)")
        self.classes_ = unique_labels(labels)
        if len(self.classes_) < 2:
            raise ValueError(f"need at least two classes, got {self.classes_!r}")
        codes = np.searchsorted(self.classes_, labels)
        seed = (
            int(self.random_state)
            if self.random_state is not None
            else int(np.random.default_rng().integers(2**31))
        )
        tr, va = train_test_split(
            np.arange(len(maps)), test_size=self.validation_fraction, stratify=codes, random_state=seed
        )
        x = torch.from_numpy(maps.astype(np.float32))
        t = torch.from_numpy(codes.astype(np.int64))
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            with torch.random.fork_rng(devices=[]):
                best: tuple[float, float, int, Any] | None = None
                for wd in self.weight_decays:
                    torch.manual_seed(seed)
                    net = _build_net(
                        maps.shape[1:], len(self.classes_), self.channels, self.dropout, self.circular
                    )
                    loss, epoch, state = self._train(net, x, t, tr, va, float(wd), seed)
                    if best is None or loss < best[0]:
                        best = (loss, float(wd), epoch, net)
                        net.load_state_dict(state)
        finally:
            torch.set_num_threads(threads)
        assert best is not None
        self.best_val_loss_, self.weight_decay_, self.n_epochs_, self.net_ = best
        self.net_.eval()
        self.n_features_in_ = int(np.prod(maps.shape[1:]))
        return self

    def predict_proba(self, X: ArrayLike) -> NDArray[np.float64]:
        """Class probabilities (n, n_classes) for feature maps X (n, C, k, m)."""
        import torch

        check_is_fitted(self, "net_")
        maps = _check_maps(X)
        with torch.no_grad():
            logits = self.net_(torch.from_numpy(maps.astype(np.float32)))
            return torch.softmax(logits, dim=1).numpy().astype(np.float64)

    def predict(self, X: ArrayLike) -> NDArray[Any]:
        """Predicted labels (n,) for feature maps X (n, C, k, m)."""
        labels: NDArray[Any] = self.classes_[np.argmax(self.predict_proba(X), axis=1)]
        return labels

    # -- internals ---------------------------------------------------------
    def _train(
        self, net: Any, x: Any, t: Any, tr: NDArray[np.intp], va: NDArray[np.intp], wd: float, seed: int
    ) -> tuple[float, int, Any]:
        """Train ``net`` on rows ``tr``; return the best validation loss, its epoch and weights."""
        import torch
        import torch.nn.functional as F

        gen = torch.Generator().manual_seed(seed)
        opt = torch.optim.Adam(net.parameters(), lr=self.learning_rate, weight_decay=wd)
        tr_t, va_t = torch.from_numpy(tr), torch.from_numpy(va)
        best_loss, best_epoch, best_state, stale = float("inf"), 0, copy.deepcopy(net.state_dict()), 0
        for epoch in range(1, self.max_epochs + 1):
            net.train()
            order = tr_t[torch.randperm(len(tr_t), generator=gen)]
            for start in range(0, len(order), self.batch_size):
                idx = order[start : start + self.batch_size]
                xb = x[idx]
                if self.shift_augment:
                    xb = _roll_rows(xb, torch.randint(-self.shift_augment, self.shift_augment + 1,
                                                      (len(idx),), generator=gen))
                opt.zero_grad()
                F.cross_entropy(net(xb), t[idx]).backward()  # type: ignore[no-untyped-call]  # torch's Tensor.backward is unannotated
                opt.step()
            net.eval()
            with torch.no_grad():
                val_loss = float(F.cross_entropy(net(x[va_t]), t[va_t]))
            if val_loss < best_loss - 1e-6:
                best_loss, best_epoch, best_state, stale = val_loss, epoch, copy.deepcopy(net.state_dict()), 0
            else:
                stale += 1
                if stale >= self.patience:
                    break
        return best_loss, best_epoch, best_state


def _roll_rows(x: Any, shifts: Any) -> Any:
    """Roll each sample of x (B, C, k, m) by its own number of rows ``shifts`` (B,), like numpy.roll."""
    import torch

    b, c, k, m = x.shape
    rows = (torch.arange(k)[None, :] - shifts[:, None]) % k
    return x.gather(2, rows[:, None, :, None].expand(b, c, k, m))


def _check_maps(X: ArrayLike) -> NDArray[np.float64]:
    maps = np.asarray(X, dtype=np.float64)
    if maps.ndim != 4:
        raise ValueError(f"expected feature maps of shape (n, C, rows, cols), got shape {maps.shape!r}")
    if not np.isfinite(maps).all():
        raise ValueError("feature maps contain NaN or inf")
    return maps


def _build_net(shape: tuple[int, ...], n_classes: int, channels: int, dropout: float, circular: bool) -> Any:
    """The network for maps of ``shape`` (C, k, m); rows circular or zero padded."""
    from torch import nn

    def pad() -> list[Any]:
        if circular:  # rows wrap around the cylinder; columns end at the handle's ends
            return [nn.CircularPad2d((0, 0, 1, 1)), nn.ZeroPad2d((1, 1, 0, 0))]
        return [nn.ZeroPad2d(1)]

    c, k, m = shape
    return nn.Sequential(
        *pad(),
        nn.Conv2d(c, channels, 3),
        nn.ReLU(),
        *pad(),
        nn.Conv2d(channels, 2 * channels, 3),
        nn.ReLU(),
        nn.Flatten(),
        nn.Dropout(dropout),
        nn.Linear(2 * channels * k * m, n_classes),
    )


def _pipeline(cnn: TactileCNN) -> Pipeline:
    return Pipeline([("features", FeatureExtractor()), ("scale", MapStandardizer()), ("cnn", cnn)])


def make_cnn(*, random_state: int | None = None) -> Pipeline:
    """The ``"cnn"`` baseline on raw windows (n, T, rows, cols); needs torch."""
    require_torch()
    return _pipeline(TactileCNN(random_state=random_state))


def make_cnn_circular(*, random_state: int | None = None) -> Pipeline:
    """Ours: the CNN with circular row padding and +-2-row rotation augmentation; needs torch."""
    require_torch()
    return _pipeline(TactileCNN(circular=True, shift_augment=2, random_state=random_state))
