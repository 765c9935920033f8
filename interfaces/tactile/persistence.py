"""Save and load trained intent classifiers without pickle's risks.

The file is a skops archive (``.skops``, a zip of JSON and ``.npy`` arrays;
no pickle). Loading only builds types that skops trusts by default or that
:data:`ALLOWED_TYPES` names; a file holding any other type is refused before
anything is built. The zip comment carries a marker and a SHA-256 over the
archive's members, so a foreign zip or a file edited after saving is refused
too (the checksum detects corruption and edits; the allow-list is what keeps
a hostile file from running code).

To let a new classifier type be saved, add its dotted name to
:data:`ALLOWED_TYPES` (one line). Every factory method but the CNNs can be
saved; a torch network is not a type skops can load safely, so ``cnn`` and
``cnn-circular`` models are refused by name (retrain them instead).
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

from interfaces.errors import ModelFileError

__all__ = ["ALLOWED_TYPES", "load_classifier", "save_classifier"]

log = logging.getLogger(__name__)

#: Types beyond skops' defaults that a Tac-Nav classifier file may hold.
ALLOWED_TYPES: tuple[str, ...] = (
    "interfaces.tactile.baselines.CovarianceRidge",
    "interfaces.tactile.baselines.TaxelSeries",
    "interfaces.tactile.cksvm.CylindricalKernelSVC",
    "interfaces.tactile.cksvm.CylindricalKernelSearchCV",
    "interfaces.tactile.features.FeatureExtractor",
    "interfaces.tactile.features.Flattener",
    "interfaces.tactile.features.MapStandardizer",
    "interfaces.tactile.responsive.ResponsiveIntentModel",
    "interfaces.tactile.stream_training.RecentWindow",
    "interfaces.tactile.stream_training.TransitionFeatures",
    "pyriemann.classification.MDM",
    "pyriemann.estimation.Covariances",
    "sklearn.metrics._scorer._PassthroughScorer",
    "sklearn.model_selection._split.StratifiedKFold",
    # scikit-learn 1.7 (the last release for Python 3.10) keeps these plain records in fitted pipelines
    "sklearn.utils._metadata_requests.MetadataRequest",
    "sklearn.utils._metadata_requests.MethodMetadataRequest",
)

_FORMAT = "tacnav-classifier"
_VERSION = 1


def _digest(archive: zipfile.ZipFile) -> str:
    h = hashlib.sha256()
    for name in sorted(archive.namelist()):
        h.update(name.encode() + b"\0")
        h.update(archive.read(name))
        h.update(b"\0")
    return h.hexdigest()


def _refuse_foreign_types(data: bytes, where: str) -> list[str]:
    import skops.io as sio

    untrusted = sio.get_untrusted_types(data=data)
    foreign = sorted(set(untrusted) - set(ALLOWED_TYPES))
    if foreign:
        raise ModelFileError(f"{where} holds types outside the allow-list: {foreign!r}")
    return [str(name) for name in untrusted]


def save_classifier(model: Any, path: str | os.PathLike[str]) -> Path:
    """Write a fitted classifier to ``path`` (a ``.skops`` file), atomically.

    Raises
    ------
    ModelFileError
        If the model holds a type that :func:`load_classifier` would refuse
        (nothing is written then).
    FileExistsError
        If ``path`` exists (nothing is overwritten silently).
    """
    import skops.io as sio

    target = Path(path)
    if target.exists():
        raise FileExistsError(f"model file {str(target)!r} exists; not overwriting it")
    data = sio.dumps(model)
    _refuse_foreign_types(data, f"model of type {type(model).__name__!r}")
    buffer = io.BytesIO(data)
    with zipfile.ZipFile(buffer, "a") as archive:
        archive.comment = json.dumps(
            {"format": _FORMAT, "version": _VERSION, "sha256": _digest(archive)}, sort_keys=True
        ).encode()
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(buffer.getvalue())
            f.flush()
            os.fsync(f.fileno())
        os.link(tmp, target)  # fails if target appeared meanwhile: never overwrite
    finally:
        os.unlink(tmp)
    log.info("saved classifier %s to %s", type(model).__name__, target)
    return target


def load_classifier(path: str | os.PathLike[str]) -> Any:
    """Read a classifier written by :func:`save_classifier`.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ModelFileError
        If the file is not a Tac-Nav classifier file, was changed after it
        was saved, or holds a type outside the allow-list.
    """
    import skops.io as sio

    source = Path(path)
    data = source.read_bytes()
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            try:
                header = json.loads(archive.comment.decode() or "{}")
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ModelFileError(f"{str(source)!r} is not a Tac-Nav classifier file (bad header)") from exc
            if not isinstance(header, dict) or header.get("format") != _FORMAT:
                raise ModelFileError(f"{str(source)!r} is not a Tac-Nav classifier file (no {_FORMAT!r} header)")
            if header.get("version") != _VERSION:
                raise ModelFileError(
                    f"{str(source)!r} has format version {header.get('version')!r}, expected {_VERSION}"
                )
            try:
                digest = _digest(archive)
            except (zipfile.BadZipFile, OSError) as exc:
                raise ModelFileError(f"{str(source)!r} is damaged ({exc})") from exc
            if header.get("sha256") != digest:
                raise ModelFileError(f"{str(source)!r} was changed after it was saved (checksum mismatch)")
    except zipfile.BadZipFile as exc:
        raise ModelFileError(f"{str(source)!r} is not a Tac-Nav classifier file (not a zip archive)") from exc
    trusted = _refuse_foreign_types(data, repr(str(source)))
    try:
        return sio.loads(data, trusted=trusted)
    except Exception as exc:  # skops raises many kinds on malformed content
        raise ModelFileError(f"{str(source)!r} could not be loaded: {exc}") from exc
