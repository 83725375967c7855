"""The calibration targets of docs/robot.md, measured on the default robot."""
import dataclasses

import numpy as np
import pytest

from tdcr_lite import calibration
from tdcr_lite.robot import RobotParams


@pytest.fixture(scope="module")
def loop():
    return calibration.hysteresis_loop()


def test_hysteresis_loop_width_is_5_to_25_percent_of_travel(loop):
    assert 0.05 <= loop.ratio <= 0.25
    assert loop.travel_mm > 200.0  # the sweep covers a large part of the workspace


def test_loop_width_comes_from_the_hysteresis_model(loop):
    """The measurement is sensitive: without play operators, stick-slip and creep the loop nearly closes, and
    the play operators alone account for a good part of it (creep adds rate dependence even at a 40 s period)."""
    no_play = dataclasses.replace(RobotParams(), play_widths_mm=(0.0, 0.0, 0.0, 0.0))
    nothing = dataclasses.replace(no_play, static_friction_rad=0.0, kinetic_friction_rad=0.0, creep_fraction=0.0)
    full = loop.ratio
    assert calibration.hysteresis_loop(nothing).ratio < 0.02
    assert calibration.hysteresis_loop(no_play).ratio < 0.7 * full


def test_dominant_lag_time_constant_between_0p1_and_1_s():
    step = calibration.step_response()
    assert 0.1 <= step.time_constant_s <= 1.0
    # The lag is visible: the tip is still short of its final value when the motors have arrived.
    arrived = np.argmax(step.motor_progress >= 1.0)
    assert step.tip_progress[arrived] < 0.95


def test_path_dependence_at_least_2_mm():
    result = calibration.path_dependence()
    assert result.distance_mm >= 2.0


def test_sessions_drift_apart():
    drift = calibration.session_drift(n_sessions=4)
    assert drift["spread_mm"] > 1.0


def test_workspace_is_a_dome_above_the_base():
    pts = calibration.workspace_points(n=500)
    assert pts.shape == (500, 3)
    assert (np.linalg.norm(pts, axis=1) <= 600.0 + 1e-6).all() and pts[:, 2].min() > 0
