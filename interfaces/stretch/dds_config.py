"""Which Cyclone DDS configuration and domain a DDS participant uses.

Cyclone DDS reads ``CYCLONEDDS_URI`` when a process creates its first domain
participant. Without a profile it picks the machine's first external interface
and multicasts: fine on a robot's network, never in tests, CI or the demo.
Those call :func:`use_loopback_profile` first, which points ``CYCLONEDDS_URI``
at the project's loopback-only profile (127.0.0.1, no multicast) unless the
user already chose a profile.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

from interfaces.errors import ConfigurationError

__all__ = ["LOOPBACK_PROFILE", "check_domain", "describe_config", "domain_from_env", "use_loopback_profile"]

LOOPBACK_PROFILE: Path = Path(__file__).resolve().with_name("cyclonedds-loopback.xml")
"""The project's loopback-only Cyclone DDS profile."""


def use_loopback_profile(environ: MutableMapping[str, str] | None = None) -> str:
    """Set ``CYCLONEDDS_URI`` to the loopback profile if it is unset; return the value in force.

    Call before the first DDS participant of the process is created (and pass
    the environment on to child processes).
    """
    env = os.environ if environ is None else environ
    if not env.get("CYCLONEDDS_URI"):
        env["CYCLONEDDS_URI"] = LOOPBACK_PROFILE.as_uri()
    return env["CYCLONEDDS_URI"]


def describe_config(environ: MutableMapping[str, str] | None = None) -> str:
    """One line naming the Cyclone profile in force, for messages to the user."""
    env = os.environ if environ is None else environ
    uri = env.get("CYCLONEDDS_URI")
    if not uri:
        return "CYCLONEDDS_URI is unset (Cyclone's default: the first network interface, multicast)"
    if uri == LOOPBACK_PROFILE.as_uri():
        return f"CYCLONEDDS_URI={uri} (loopback only: reaches processes on this machine, not a robot)"
    return f"CYCLONEDDS_URI={uri}"


def check_domain(domain: object) -> int:
    """``domain`` as a DDS domain id.

    Raises
    ------
    ValueError
        Unless it is an integer in 0..232 (the ids Cyclone DDS can map to ports).
    """
    if isinstance(domain, bool) or not isinstance(domain, int) or not 0 <= domain <= 232:
        raise ValueError(f"DDS domain {domain!r}: expected an integer domain id 0..232")
    return domain


def domain_from_env(environ: MutableMapping[str, str] | None = None) -> int:
    """The DDS domain id from ``ROS_DOMAIN_ID`` (default 0), as ROS 2 reads it.

    Raises
    ------
    ConfigurationError
        If ``ROS_DOMAIN_ID`` is set but not an integer in 0..232 (a ValueError).
    """
    env = os.environ if environ is None else environ
    raw = env.get("ROS_DOMAIN_ID", "").strip()
    if not raw:
        return 0
    try:
        return check_domain(int(raw))
    except ValueError as exc:
        raise ConfigurationError(f"ROS_DOMAIN_ID={raw!r}: expected an integer domain id 0..232") from exc
