"""The tactile skin: features, the cylindrical kernel, CK-SVM, the classifier factory, the simulated skin.

``import interfaces.tactile`` needs no sensor, no display and no torch.
"""

from interfaces.tactile.cksvm import CylindricalKernelSearchCV, CylindricalKernelSVC
from interfaces.tactile.factory import make_intent_classifier
from interfaces.tactile.features import FEATURE_NAMES, extract_features
from interfaces.tactile.kernel import cylindrical_distances, cylindrical_kernel, shift_penalty
from interfaces.tactile.persistence import load_classifier, save_classifier
from interfaces.tactile.skin import (
    DEFAULT_SKIN,
    GripModel,
    SimulatedSkin,
    SkinParams,
    grip_dataset,
    paper_dataset,
    participant_grip,
    total_pressure,
)

__all__ = [
    "DEFAULT_SKIN",
    "FEATURE_NAMES",
    "CylindricalKernelSVC",
    "CylindricalKernelSearchCV",
    "GripModel",
    "SimulatedSkin",
    "SkinParams",
    "cylindrical_distances",
    "cylindrical_kernel",
    "extract_features",
    "grip_dataset",
    "load_classifier",
    "make_intent_classifier",
    "paper_dataset",
    "participant_grip",
    "save_classifier",
    "shift_penalty",
    "total_pressure",
]
