"""``[conditions.tactile]`` of a protocol file as a frozen, validated config."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from interfaces.config_table import check_table_keys
from interfaces.tactile.output_filter import (
    OUTPUT_FILTERS,
    OutputFilter,
    make_output_filter,
)

__all__ = ["TACTILE_MODELS", "TactileConfig"]

#: The models a calibration can train for the tactile decoder ([conditions.tactile].model).
TACTILE_MODELS: tuple[str, ...] = ("paper", "responsive")


@dataclass(frozen=True, slots=True)
class TactileConfig:
    """Every parameter of the tactile controller (defaults: the paper's values).

    Attributes
    ----------
    controller : str
        Always "tactile" (the protocol's controller name).
    max_linear : float
        Forward speed cap, m/s.
    max_angular : float
        Yaw rate cap, rad/s.
    turn_rate : float
        Yaw rate while turn_left / turn_right is emitted, rad/s (<= max_angular).
    speed_step : float
        Forward speed added per emitted speed_up, m/s (<= max_linear).
    window_s : float
        Decoder window, s.
    step_s : float
        Decoder hop, s.
    window_samples : int
        Frames per resampled window (the classifier's training length).
    model : str
        What the calibration trains for this decoder: ``"paper"`` (the
        CK-SVM on the prompted one-second windows, Section III-B) or
        ``"responsive"`` (ours: :class:`~interfaces.tactile.responsive.ResponsiveIntentModel`,
        read by the ``evidence`` output filter; the two go together).
    output_filter : str
        Name of the output filter (see :mod:`interfaces.tactile.output_filter`).
    buffer_length : int
        The filter's buffer length (the paper: 7).
    filter_params : mapping of str to mapping
        Extra keyword arguments per filter name; only the chosen one is used.
    grip_release_s : float
        Total pressure below the threshold for longer than this stops, s.
    grip_restore_s : float
        The total must stay at or above the threshold this long to count as
        a grip again (so one noisy frame neither cancels a release nor
        restarts the robot), s.
    grip_threshold : float
        Default threshold on the sum of tared taxels when the calibration gives none.
    sensor_silence_s : float
        No valid frame for longer than this stops, s; also the decoder's
        largest allowed hole inside a window.
    """

    controller: str = "tactile"
    max_linear: float = 0.15
    max_angular: float = 0.15
    turn_rate: float = 0.15
    speed_step: float = 0.01
    window_s: float = 1.0
    step_s: float = 0.1
    window_samples: int = 45
    model: str = "paper"
    output_filter: str = "unanimous"
    buffer_length: int = 7
    filter_params: Mapping[str, Mapping[str, Any]] = field(default_factory=lambda: MappingProxyType({}))
    grip_release_s: float = 0.3
    grip_restore_s: float = 0.1
    grip_threshold: float = 2.0
    sensor_silence_s: float = 0.2

    _POSITIVE = (
        "max_linear", "max_angular", "turn_rate", "speed_step", "window_s", "step_s",
        "grip_release_s", "grip_restore_s", "grip_threshold", "sensor_silence_s",
    )

    @classmethod
    def from_mapping(cls, d: Mapping[str, Any]) -> TactileConfig:
        """Build and validate from a ``[conditions.tactile]`` table.

        Missing keys take the defaults. Raises ``ValueError`` naming the bad
        key and value and what was expected.
        """
        check_table_keys(d, cls, "tactile config")
        kwargs: dict[str, Any] = {}
        for key, value in d.items():
            if key in cls._POSITIVE:
                finite = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
                if not finite or value <= 0:
                    raise ValueError(f"{key} = {value!r}: expected a number > 0")
                value = float(value)
            elif key in ("window_samples", "buffer_length"):
                least = 2 if key == "window_samples" else 1
                if isinstance(value, bool) or not isinstance(value, int) or value < least:
                    raise ValueError(f"{key} = {value!r}: expected an integer >= {least}")
            elif key == "controller" and value != "tactile":
                raise ValueError(f"controller = {value!r}: expected 'tactile'")
            elif key == "model" and value not in TACTILE_MODELS:
                raise ValueError(f"model = {value!r}: expected one of {list(TACTILE_MODELS)}")
            elif key == "output_filter" and value not in OUTPUT_FILTERS:
                raise ValueError(f"output_filter = {value!r}: expected one of {sorted(OUTPUT_FILTERS)}")
            elif key == "filter_params":
                if not isinstance(value, Mapping) or not all(isinstance(v, Mapping) for v in value.values()):
                    raise ValueError(f"filter_params = {value!r}: expected a table of filter name -> table")
                value = MappingProxyType({k: MappingProxyType(dict(v)) for k, v in value.items()})
            kwargs[key] = value
        config = cls(**kwargs)
        if config.turn_rate > config.max_angular:
            raise ValueError(f"turn_rate = {config.turn_rate!r}: expected at most max_angular = {config.max_angular!r}")
        if config.speed_step > config.max_linear:
            raise ValueError(f"speed_step = {config.speed_step!r}: expected at most max_linear = {config.max_linear!r}")
        if config.step_s > config.window_s:
            raise ValueError(f"step_s = {config.step_s!r}: expected at most window_s = {config.window_s!r}")
        if (config.model == "responsive") != (config.output_filter == "evidence"):
            raise ValueError(
                f"model = {config.model!r} with output_filter = {config.output_filter!r}: expected "
                "model = 'responsive' with output_filter = 'evidence' (it reads that model's scores), "
                "or model = 'paper' with any other filter"
            )
        for name in {config.output_filter, *config.filter_params}:
            try:
                config.make_filter(name)
            except ValueError as exc:
                raise ValueError(f"filter_params.{name}: {exc}") from exc
        return config

    def make_filter(self, name: str | None = None) -> OutputFilter:
        """A fresh output filter: ``name`` (default the configured one) with its params."""
        name = self.output_filter if name is None else name
        params = {"length": self.buffer_length, **dict(self.filter_params.get(name, {}))}
        return make_output_filter(name, params)
