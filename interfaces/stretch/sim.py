"""The ``sim`` robot link: a simulated Stretch 3 in the simulated study room.

No threads: the simulation advances only when asked, up to the link's clock.
With a :class:`~interfaces.clock.ManualClock` it runs as fast as the CPU allows;
with a monotonic clock it follows real time (the caller paces itself).

How a trial loop drives it (20 Hz, ``dt = 0.05`` s)::

    clock = ManualClock()
    with SimLink(limits, room=room, params=params, clock=clock, events=log) as link:
        while running:
            v = controller.poll(clock.now())
            link.send(v)               # through the safety gate, at the current time
            link.step(dt)              # clock.advance(dt), then simulate up to it
            odom = link.latest_odometry()

``step(dt)`` is ``clock.advance(dt)`` followed by :meth:`SimLink.update`; with
a clock the loop advances itself (or a monotonic clock), call
:meth:`SimLink.update` (``send`` and ``latest_odometry`` call it too).

Inside :meth:`SimLink.update`, in simulated time and in fixed steps: the safety
gate is ticked at its 20 Hz (watchdog, acceleration ramp, republishing), its
output reaches the driver model (0.5 s command timeout), the base moves within
its limits, the footprint is checked against the room (``collision`` and
``near_miss`` events; a step that would overlap a wall keeps only the part of
it that stays clear, see :meth:`SimLink._check_room`), and odometry is sampled
at 30 Hz.

Odometry is in the odometry frame: (0, 0, 0) where the robot stood when the
link was made (or :meth:`SimLink.reset`), like the real driver's ``/odom``;
``room.locate(odom.pose)`` gives the pose in the room, and
:attr:`SimLink.room_pose` is the simulation's ground truth.
"""

from __future__ import annotations

import logging
from types import TracebackType

from interfaces.clock import Clock, ManualClock
from interfaces.compat import Self
from interfaces.errors import RobotLinkError
from interfaces.events import EventSink, null_sink
from interfaces.stretch.kinematics import BaseParams, DiffDriveBase, relative
from interfaces.stretch.room import Room
from interfaces.stretch.safety import SafetyGate, SafetyLimits
from interfaces.types import Intent, OdometrySample, Pose2D, TactileFrame, Velocity

__all__ = ["SimLink"]

log = logging.getLogger(__name__)

_EPS = 1e-9


class _SimTime:
    """The simulation's own time, the clock of the sim link's safety gate."""

    def __init__(self, base: DiffDriveBase) -> None:
        self._base = base

    def now(self) -> float:
        return self._base.t


class SimLink:
    """A simulated Stretch base behind the shared safety gate.

    Parameters
    ----------
    limits : SafetyLimits
        The safety gate's limits (the condition's).
    room : Room, optional
        The room; without one the robot drives in free space (no collisions).
    params : BaseParams, optional
        The base's limits and the integration step.
    clock : Clock, optional
        The trial's clock. Default: a new :class:`ManualClock` at 0 s (see
        :attr:`clock`).
    events : EventSink, optional
        Receives ``safety``, ``collision`` and ``near_miss`` events.
    start : Pose2D, optional
        Start pose in the room (default: ``room.start``, else the origin).
    seed : int or None, optional
        Seed of the base's speed noise (``params.velocity_noise``).
    """

    def __init__(
        self,
        limits: SafetyLimits,
        *,
        room: Room | None = None,
        params: BaseParams | None = None,
        clock: Clock | None = None,
        events: EventSink = null_sink,
        start: Pose2D | None = None,
        seed: int | None = None,
    ) -> None:
        self.room = room
        self.params = params if params is not None else BaseParams()
        self.clock: Clock = clock if clock is not None else ManualClock()
        self._events = events
        self._seed = seed
        self._start = start if start is not None else (room.start if room is not None else Pose2D(0.0, 0.0, 0.0))
        self._limits = limits
        self.reset()

    def reset(self, start: Pose2D | None = None) -> None:
        """Place the robot (still) at ``start`` (default: the start pose) and zero odometry.

        The safety gate is replaced by a fresh one (any estop is cleared).
        """
        if start is not None:
            self._start = start
        self._base = DiffDriveBase(self.params, self._start, t0=self.clock.now(), seed=self._seed)
        self.gate = SafetyGate(
            self._limits, self._to_driver, clock=_SimTime(self._base), events=self._events
        )
        self._next_tick = self._base.t
        self._next_odom = self._base.t
        self._odom: OdometrySample | None = None
        self._in_contact = False
        self._near = False
        self.collisions = 0
        self.near_misses = 0

    # -- RobotLink ----------------------------------------------------------

    def send(self, velocity: Velocity) -> None:
        """Command ``velocity`` through the safety gate at the clock's current time.

        Raises
        ------
        RobotLinkError
            After :meth:`close`.
        """
        if self.gate.closed:
            raise RobotLinkError("SimLink is closed; open a new link (or reset() this one)")
        self.update()
        self.gate.command(velocity)

    def latest_odometry(self) -> OdometrySample | None:
        """The latest 30 Hz odometry sample (odometry frame), None before the first."""
        self.update()
        return self._odom

    def close(self) -> None:
        """Stop the base (zero through the gate) and refuse further motion."""
        if not self.gate.closed:
            self.update()
            self.gate.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # -- the rest of RobotLink (what the trial loop uses) ---------------------

    def publish_intent(self, intent: Intent) -> None:
        """No-op: there is no one listening to a simulation."""

    def publish_tactile(self, frame: TactileFrame) -> None:
        """No-op: there is no one listening to a simulation."""

    def set_limits(self, limits: SafetyLimits) -> None:
        """Enforce new safety limits (e.g. at a new condition)."""
        self._limits = limits
        self.gate.set_limits(limits)

    @property
    def output(self) -> Velocity:
        """The velocity that last left the safety gate (``gate.output``)."""
        return self.gate.output

    @property
    def estopped(self) -> bool:
        """True while the gate's emergency stop is latched."""
        return self.gate.estopped

    def estop(self, reason: str = "estop") -> None:
        """Latch an emergency stop (see :meth:`SafetyGate.estop`)."""
        self.update()
        self.gate.estop(reason)

    def clear_estop(self) -> None:
        """Release a latched emergency stop."""
        self.gate.clear_estop()

    # -- simulation ---------------------------------------------------------

    @property
    def room_pose(self) -> Pose2D:
        """Ground truth: the robot's pose in the room, now."""
        return self._base.pose

    @property
    def sim_time(self) -> float:
        """Time the simulation has reached, s (at most one step behind the clock)."""
        return self._base.t

    def step(self, dt: float) -> None:
        """Advance the clock by ``dt`` s (it must be a ManualClock), then :meth:`update`."""
        if not isinstance(self.clock, ManualClock):
            raise TypeError(f"step() needs a ManualClock, the link has {self.clock!r}; call update() instead")
        self.clock.advance(dt)
        self.update()

    def update(self) -> None:
        """Simulate, in fixed steps, up to the clock's current time."""
        end = self.clock.now()
        base, step = self._base, self.params.step_s
        tick_period = self.gate.period_s
        odom_period = 1.0 / self.params.odometry_rate_hz
        while base.t + step <= end + _EPS:
            if base.t >= self._next_tick - _EPS:
                self.gate.tick()
                self._next_tick += tick_period
            before = base.pose
            base.step()
            if self.room is not None:
                self._check_room(before)
            if base.t >= self._next_odom - _EPS:
                self._odom = self._sample()
                self._next_odom += odom_period

    def _to_driver(self, velocity: Velocity) -> None:
        """The gate's output reaches the simulated driver (stamped with simulated time)."""
        self._base.command(velocity, self._base.t)

    def _sample(self) -> OdometrySample:
        b = self._base
        x, y, yaw = relative(self._start, b.pose)
        return OdometrySample(b.t, x, y, yaw, b.velocity.linear, b.velocity.angular)

    def _check_room(self, before: Pose2D) -> None:
        """Collision and near-miss detection after a step (``before``: the pose before it).

        A step whose footprint would overlap a wall or obstacle (a collision)
        keeps only a part of it that stays clear: its rotation alone (the base
        turns in place, its speed along the ground dropped), else its
        translation alone (its turn dropped), else nothing (the base is put
        back where it was and stops). So a base touching a wall can still
        turn away from it or move away, and no accepted pose ever overlaps a
        wall. A collision is one event until the clearance grows past
        ``near_miss_m`` again. A near miss is one event per approach closer
        than ``near_miss_m``.
        """
        assert self.room is not None
        base = self._base
        clearance = self.room.clearance(base.pose)
        if clearance <= 0.0:
            x, y, yaw = base.pose
            turned, moved = Pose2D(before.x, before.y, yaw), Pose2D(x, y, before.yaw)
            if self.room.clearance(turned) > 0.0:
                base.pose = turned
                base.velocity = Velocity(0.0, base.velocity.angular)
            elif self.room.clearance(moved) > 0.0:
                base.pose = moved
                base.velocity = Velocity(base.velocity.linear, 0.0)
            else:
                base.pose = before
                base.halt()
            if not self._in_contact:
                self._in_contact = True
                self.collisions += 1
                log.info("collision at (%.2f, %.2f), overlap %.3f m", x, y, -clearance)
                self._events("collision", x=x, y=y, clearance=clearance)
            return
        near = clearance < self.room.near_miss_m
        if not near:
            self._in_contact = False
        elif not self._near and not self._in_contact:
            self.near_misses += 1
            self._events("near_miss", x=base.pose.x, y=base.pose.y, clearance=clearance)
        self._near = near
