"""Which Cyclone profile and domain a participant gets."""

from __future__ import annotations

import pytest

from interfaces.stretch.dds_config import (
    LOOPBACK_PROFILE,
    check_domain,
    describe_config,
    domain_from_env,
    use_loopback_profile,
)


def test_loopback_profile_is_shipped_and_names_only_loopback() -> None:
    text = LOOPBACK_PROFILE.read_text()
    assert '<NetworkInterface name="lo"/>' in text and "<AllowMulticast>false</AllowMulticast>" in text


def test_use_loopback_profile_only_when_unset() -> None:
    env: dict[str, str] = {}
    assert use_loopback_profile(env) == LOOPBACK_PROFILE.as_uri() == env["CYCLONEDDS_URI"]
    mine = {"CYCLONEDDS_URI": "file:///etc/robot.xml"}
    assert use_loopback_profile(mine) == "file:///etc/robot.xml"
    assert describe_config(mine) == "CYCLONEDDS_URI=file:///etc/robot.xml"
    assert "loopback only" in describe_config(env)
    assert "unset" in describe_config({})


def test_domain_from_the_environment() -> None:
    assert domain_from_env({}) == 0
    assert domain_from_env({"ROS_DOMAIN_ID": " 42 "}) == 42
    with pytest.raises(ValueError, match=r"ROS_DOMAIN_ID='x': expected an integer domain id 0..232"):
        domain_from_env({"ROS_DOMAIN_ID": "x"})
    with pytest.raises(ValueError, match=r"ROS_DOMAIN_ID='300'"):
        domain_from_env({"ROS_DOMAIN_ID": "300"})


@pytest.mark.parametrize("bad", [-1, 233, 1.5, "7", True])
def test_check_domain(bad: object) -> None:
    with pytest.raises(ValueError, match=f"DDS domain {bad!r}"):
        check_domain(bad)
