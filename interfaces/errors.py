"""Exception types of the device layer. Each refines the built-in it subclasses."""

from __future__ import annotations

__all__ = [
    "ConfigurationError",
    "DeviceError",
    "JoystickError",
    "NotFittedError",
    "ModelFileError",
    "OptionalDependencyError",
    "RecognizerError",
    "RobotLinkError",
    "SensorDisconnectedError",
    "SensorError",
    "SensorTimeoutError",
]


class ConfigurationError(ValueError):
    """A setting (protocol file, environment variable, profile) is missing or wrong."""


class DeviceError(RuntimeError):
    """A device (sensor, joystick, microphone, robot link) failed."""


class SensorError(DeviceError):
    """The tactile sensor failed."""


class SensorDisconnectedError(SensorError, ConnectionError):
    """The sensor's port disappeared."""


class SensorTimeoutError(SensorError, TimeoutError):
    """The sensor went silent for longer than allowed."""


class RobotLinkError(DeviceError, ConnectionError):
    """The robot link was lost (no odometry) or refused a command."""


class NotFittedError(ValueError, AttributeError):
    """An estimator was used before ``fit``."""


class ModelFileError(ValueError):
    """A saved model file is foreign, tampered with or unreadable."""


class OptionalDependencyError(ImportError):
    """An optional dependency (such as torch for the CNN) is not installed."""


class JoystickError(DeviceError):
    """No usable joystick, or the joystick named in the protocol is missing."""


class RecognizerError(DeviceError):
    """The speech recogniser (or its audio input) failed or is not installed."""
