"""The simulated tactile skin: raw windows and frame streams for tests and the demo.

Two generators share one parameter record, :class:`SkinParams`; each lives in
its own module and this one re-exports both (the import path scripts use):

* :mod:`interfaces.tactile.skin_paper` -- :func:`paper_dataset`, the paper's
  simulated dataset (Section IV-B): base patterns, rotational shifts, noise.
* :mod:`interfaces.tactile.skin_grip` -- :class:`GripModel`, a per-participant
  grip for a realistic stand-in for real data, and the :class:`SimulatedSkin`
  source replaying it.
* :mod:`interfaces.tactile.skin_params` -- :class:`SkinParams`, the geometry
  and :func:`total_pressure`.
"""

from __future__ import annotations

from interfaces.tactile.skin_grip import GripModel, Hold, SimulatedSkin, grip_dataset, participant_grip
from interfaces.tactile.skin_paper import paper_base_patterns, paper_dataset, paper_envelope
from interfaces.tactile.skin_params import DEFAULT_SKIN, SkinParams, total_pressure

__all__ = [
    "DEFAULT_SKIN",
    "GripModel",
    "Hold",
    "SimulatedSkin",
    "SkinParams",
    "grip_dataset",
    "paper_base_patterns",
    "paper_dataset",
    "paper_envelope",
    "participant_grip",
    "total_pressure",
]
