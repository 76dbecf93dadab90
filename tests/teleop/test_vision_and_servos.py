"""Head -> viewpoint mapping (pure) and the servo driver mock."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from teleopit_envs.math import quat as qm
from teleopit_teleop.servos import MockServoDriver, ServoCalibration
from teleopit_teleop.vision import (
    ViewCommand,
    ViewpointConfig,
    ViewpointController,
    apply_dead_zone,
    head_yaw_pitch_in_torso,
    viewpoint_step,
)

X, Y, Z = np.eye(3)
IDENT = np.array([1.0, 0.0, 0.0, 0.0])
RAW = ViewpointConfig(dead_zone_rad=0.0, smoothing_tau_s=0.0, yaw_limits_rad=(-3.0, 3.0), pitch_limits_rad=(-1.5, 1.5))


def yaw_pitch_quat(yaw, pitch):
    """Head turned ``yaw`` (left, about +Z) then tilted ``pitch`` down (about the left axis -X)."""
    return qm.multiply(qm.from_axis_angle(Z, yaw), qm.from_axis_angle(-X, pitch))


def test_relative_angles_hand_computed():
    cmd = head_yaw_pitch_in_torso(yaw_pitch_quat(0.4, 0.3), IDENT, RAW)
    assert cmd.yaw == pytest.approx(0.4) and cmd.pitch == pytest.approx(0.3)


def test_torso_rotation_does_not_move_the_view():
    torso = qm.from_axis_angle(Z, 1.0)
    head = qm.multiply(torso, yaw_pitch_quat(0.2, -0.1))
    cmd = head_yaw_pitch_in_torso(head, torso, RAW)
    assert cmd.yaw == pytest.approx(0.2) and cmd.pitch == pytest.approx(-0.1)
    still = head_yaw_pitch_in_torso(torso, torso, RAW)
    assert still.yaw == pytest.approx(0.0, abs=1e-12) and still.pitch == pytest.approx(0.0, abs=1e-12)


def test_dead_zone_is_continuous():
    assert apply_dead_zone(0.01, 0.02) == 0.0
    assert apply_dead_zone(-0.05, 0.02) == pytest.approx(-0.03)
    assert apply_dead_zone(0.0200001, 0.02) == pytest.approx(1e-7)


def test_limits_and_dead_zone_apply():
    cfg = ViewpointConfig(dead_zone_rad=0.05, smoothing_tau_s=0.0, yaw_limits_rad=(-0.5, 0.5), pitch_limits_rad=(-0.2, 0.4))
    small = viewpoint_step(ViewCommand(0, 0), yaw_pitch_quat(0.03, -0.04), IDENT, 0.02, cfg)
    assert small == ViewCommand(0.0, 0.0)
    big = viewpoint_step(ViewCommand(0, 0), yaw_pitch_quat(1.2, 0.9), IDENT, 0.02, cfg)
    assert big.yaw == pytest.approx(0.5) and big.pitch == pytest.approx(0.4)


def test_smoothing_converges_exponentially():
    cfg = ViewpointConfig(dead_zone_rad=0.0, smoothing_tau_s=0.1)
    ctl = ViewpointController(cfg)
    head = yaw_pitch_quat(0.6, 0.0)
    first = ctl.step(head, IDENT, 1 / 60).yaw
    assert first == pytest.approx(0.6 * (1 - math.exp(-1 / 6)))
    yaws = [ctl.step(head, IDENT, 1 / 60).yaw for _ in range(59)]
    assert all(b > a for a, b in itertools.pairwise(yaws))
    assert yaws[-1] == pytest.approx(0.6 * (1 - math.exp(-10)), rel=1e-6)
    ctl.reset()
    assert ctl.command == ViewCommand(0.0, 0.0)


def test_config_validates():
    with pytest.raises(ValueError, match="yaw_limits_rad"):
        ViewpointConfig(yaw_limits_rad=(1.0, -1.0))
    with pytest.raises(ValueError, match="orthonormal"):
        ViewpointConfig(forward_axis=(0.0, 0.0, 1.0))


def test_servo_calibration_and_mock():
    cal = ServoCalibration(center_ticks=2048, min_ticks=1500, max_ticks=2600)
    assert cal.to_ticks(0.0) == 2048 and cal.to_ticks(10.0) == 2600 and cal.to_ticks(-10.0) == 1500
    assert cal.to_rad(cal.to_ticks(0.5)) == pytest.approx(0.5, abs=1 / cal.ticks_per_rad)
    flipped = ServoCalibration(direction=-1)
    assert flipped.to_ticks(0.1) < 2048
    now = [0.0]
    mock = MockServoDriver(max_speed_rad_s=1.0, clock=lambda: now[0])
    with pytest.raises(RuntimeError, match="not open"):
        mock.write(ViewCommand(0.3, 0.1))
    with mock:
        mock.write(ViewCommand(0.3, -0.1))
        now[0] = 0.1
        mid = mock.read()
        assert mid.yaw == pytest.approx(0.1, abs=2e-3) and mid.pitch == pytest.approx(-0.1, abs=2e-3)
        now[0] = 1.0
        end = mock.read()
        assert end.yaw == pytest.approx(0.3, abs=2e-3)
    assert not mock.is_open and mock.writes == [(cal.to_ticks(0.3), ServoCalibration().to_ticks(-0.1))]
    with pytest.raises(ValueError, match="direction"):
        ServoCalibration(direction=2)
