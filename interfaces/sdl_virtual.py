"""An SDL virtual joystick, attached through the SDL library pygame itself uses.

SDL (>= 2.0.14) can attach a software joystick that every SDL program in the
process sees like a real one: pygame lists it, polls it and reports its
removal. Tests use it in place of a gamepad, and the simulated participant
"moves the stick" with it. It must be the very SDL instance pygame is linked
to (pygame wheels bundle their own ``libSDL2``), so this module finds the
library pygame loaded in this process and opens that file with :mod:`ctypes`.

Example
-------
>>> with VirtualJoystick(n_axes=2, n_buttons=4) as stick:   # doctest: +SKIP
...     stick.set_axis(1, -1.0)       # push forward
...     stick.detach()                # "unplug"
"""

from __future__ import annotations

import ctypes
import glob
import logging
from collections.abc import Callable
from pathlib import Path
from types import TracebackType

from interfaces.compat import Self
from interfaces.errors import DeviceError

__all__ = ["VirtualJoystick", "sdl_library"]

log = logging.getLogger(__name__)

_SDL_JOYSTICK_TYPE_GAMECONTROLLER = 1
_AXIS_MAX = 32767
_AXIS_MIN = -32768
_sdl: ctypes.CDLL | None = None


def _loaded_sdl_path() -> str | None:
    """Path of the libSDL2 already mapped into this process (Linux), if any."""
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return None
    for line in maps.splitlines():
        path = line.rsplit(" ", 1)[-1]
        name = Path(path).name
        if name.startswith(("libSDL2-2", "libSDL2.so", "libSDL2-2.0")):
            return path
    return None


def _bundled_sdl_path() -> str | None:
    """Path of the libSDL2 shipped inside the pygame wheel, if any."""
    import pygame

    root = Path(pygame.__file__).resolve().parent
    patterns = ["../pygame.libs/libSDL2-2*", ".dylibs/libSDL2*", "SDL2.dll", "../pygame.libs/SDL2*.dll"]
    for pattern in patterns:
        hits = sorted(p for p in glob.glob(str(root / pattern)) if "_" not in Path(p).name)
        if hits:
            return hits[0]
    return None


def sdl_library() -> ctypes.CDLL:
    """The SDL2 library pygame uses in this process, with the joystick calls typed.

    Raises
    ------
    DeviceError
        If pygame's SDL library cannot be found or lacks virtual joysticks.
    """
    global _sdl
    if _sdl is not None:
        return _sdl
    import pygame  # noqa: F401  (maps pygame's SDL into the process)
    import pygame.base  # noqa: F401

    path = _loaded_sdl_path() or _bundled_sdl_path()
    if path is None:
        raise DeviceError("cannot find the SDL2 library pygame uses (looked in /proc/self/maps and the pygame wheel)")
    try:
        lib = ctypes.CDLL(path)
        lib.SDL_JoystickAttachVirtual.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int]
        lib.SDL_JoystickAttachVirtual.restype = ctypes.c_int
        lib.SDL_JoystickDetachVirtual.argtypes = [ctypes.c_int]
        lib.SDL_JoystickDetachVirtual.restype = ctypes.c_int
        lib.SDL_JoystickOpen.argtypes = [ctypes.c_int]
        lib.SDL_JoystickOpen.restype = ctypes.c_void_p
        lib.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
        lib.SDL_JoystickClose.restype = None
        lib.SDL_JoystickInstanceID.argtypes = [ctypes.c_void_p]
        lib.SDL_JoystickInstanceID.restype = ctypes.c_int32
        lib.SDL_JoystickGetDeviceInstanceID.argtypes = [ctypes.c_int]
        lib.SDL_JoystickGetDeviceInstanceID.restype = ctypes.c_int32
        lib.SDL_NumJoysticks.argtypes = []
        lib.SDL_NumJoysticks.restype = ctypes.c_int
        lib.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
        lib.SDL_JoystickSetVirtualAxis.restype = ctypes.c_int
        lib.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
        lib.SDL_JoystickSetVirtualButton.restype = ctypes.c_int
        lib.SDL_GetError.argtypes = []
        lib.SDL_GetError.restype = ctypes.c_char_p
    except (OSError, AttributeError) as exc:
        raise DeviceError(f"SDL library {path!r} has no virtual joystick support (needs SDL >= 2.0.14)") from exc
    log.debug("using SDL library %s", path)
    _sdl = lib
    return lib


def _error(lib: ctypes.CDLL) -> str:
    return (lib.SDL_GetError() or b"").decode(errors="replace")


class VirtualJoystick:
    """A software joystick that pygame sees as a plugged-in device.

    Attaching initialises pygame's joystick module (and SDL's event queue,
    through ``pygame.display.init`` with whatever video driver SDL picks:
    ``SDL_VIDEODRIVER=dummy`` headless).

    Parameters
    ----------
    n_axes : int
        Number of axes (values -1..1).
    n_buttons : int
        Number of buttons.

    Attributes
    ----------
    device_index : int
        SDL device index at attach time (pygame's ``Joystick(index)``).
    instance_id : int
        SDL instance id (``event.instance_id`` in pygame's device events).
    """

    def __init__(self, n_axes: int = 2, n_buttons: int = 4) -> None:
        if not (isinstance(n_axes, int) and 0 < n_axes <= 16):
            raise ValueError(f"n_axes {n_axes!r} must be an integer in 1..16")
        if not (isinstance(n_buttons, int) and 0 <= n_buttons <= 32):
            raise ValueError(f"n_buttons {n_buttons!r} must be an integer in 0..32")
        import pygame

        if not pygame.display.get_init():
            pygame.display.init()
        pygame.joystick.init()
        self.n_axes = n_axes
        self.n_buttons = n_buttons
        self._lib = sdl_library()
        index = self._lib.SDL_JoystickAttachVirtual(_SDL_JOYSTICK_TYPE_GAMECONTROLLER, n_axes, n_buttons, 0)
        if index < 0:
            raise DeviceError(f"SDL could not attach a virtual joystick: {_error(self._lib)}")
        handle = self._lib.SDL_JoystickOpen(index)
        if not handle:
            self._lib.SDL_JoystickDetachVirtual(index)
            raise DeviceError(f"SDL could not open virtual joystick {index}: {_error(self._lib)}")
        self.device_index = int(index)
        self.instance_id = int(self._lib.SDL_JoystickInstanceID(handle))
        self._handle: int | None = handle
        pygame.event.pump()  # deliver JOYDEVICEADDED now
        log.debug("virtual joystick attached: index %d, instance %d", self.device_index, self.instance_id)

    @property
    def attached(self) -> bool:
        """True until :meth:`detach`."""
        return self._handle is not None

    def set_axis(self, axis: int, value: float) -> None:
        """Set one axis, ``value`` in -1..1 (clipped to SDL's int16 range).

        Raises
        ------
        ValueError
            If ``axis`` is out of range or ``value`` is not a finite number.
        DeviceError
            If the joystick is detached or SDL refuses.
        """
        if not (isinstance(axis, int) and 0 <= axis < self.n_axes):
            raise ValueError(f"axis {axis!r} must be an integer in 0..{self.n_axes - 1}")
        v = float(value)
        if not -1.0 - 1e-9 <= v <= 1.0 + 1e-9:
            raise ValueError(f"axis value {value!r} must be a number in -1..1")
        raw = max(_AXIS_MIN, min(_AXIS_MAX, round(v * _AXIS_MAX) if v >= 0 else round(v * -_AXIS_MIN)))
        self._call(self._lib.SDL_JoystickSetVirtualAxis, axis, raw, what=f"set axis {axis}")

    def set_button(self, button: int, pressed: bool) -> None:
        """Press (True) or release (False) one button."""
        if not (isinstance(button, int) and 0 <= button < self.n_buttons):
            raise ValueError(f"button {button!r} must be an integer in 0..{self.n_buttons - 1}")
        self._call(self._lib.SDL_JoystickSetVirtualButton, button, 1 if pressed else 0, what=f"set button {button}")

    def _call(self, fn: Callable[[object, int, int], int], index: int, value: int, *, what: str) -> None:
        if self._handle is None:
            raise DeviceError(f"virtual joystick is detached: cannot {what}")
        if fn(self._handle, index, value) < 0:
            raise DeviceError(f"SDL could not {what}: {_error(self._lib)}")

    def detach(self) -> None:
        """Unplug the joystick (SDL then sends JOYDEVICEREMOVED). Idempotent."""
        if self._handle is None:
            return
        handle, self._handle = self._handle, None
        device = self._device_index_now()
        self._lib.SDL_JoystickClose(handle)
        if device is not None and self._lib.SDL_JoystickDetachVirtual(device) < 0:
            log.warning("SDL could not detach virtual joystick: %s", _error(self._lib))
        log.debug("virtual joystick detached (instance %d)", self.instance_id)

    def _device_index_now(self) -> int | None:
        """The current device index of this joystick (indices shift when others go)."""
        for i in range(self._lib.SDL_NumJoysticks()):
            if self._lib.SDL_JoystickGetDeviceInstanceID(i) == self.instance_id:
                return i
        return None

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.detach()

    def __repr__(self) -> str:
        state = "attached" if self.attached else "detached"
        return (f"VirtualJoystick(n_axes={self.n_axes}, n_buttons={self.n_buttons}, "
                f"instance_id={self.instance_id}, {state})")

