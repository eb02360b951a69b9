import math

import numpy as np
import pytest

from chahan.control import Control, wiimote_angles

G = 9.81


@pytest.mark.parametrize("beta_deg", [0.0, 5.0, 20.0, 45.0, 70.0])
@pytest.mark.parametrize("alpha_deg", [-150.0, -30.0, 0.0, 60.0, 135.0])
def test_from_tilt_gives_that_tilt_and_direction(beta_deg, alpha_deg):
    beta, alpha = math.radians(beta_deg), math.radians(alpha_deg)
    c = Control.from_tilt(beta, alpha)
    ga = c.apparent_gravity(G)
    expected = G * np.array([math.sin(beta) * math.cos(alpha), -math.cos(beta), math.sin(beta) * math.sin(alpha)])
    np.testing.assert_allclose(ga, expected, atol=1e-12)
    b, a = c.tilt(G)
    assert b == pytest.approx(beta, abs=1e-12)
    if beta_deg > 0:
        assert math.remainder(a - alpha, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_roll_pitch_round_trip_and_signs():
    for roll, pitch in [(0.3, -0.2), (-0.7, 0.5), (0.0, 1.2)]:
        c = Control.from_roll_pitch(roll, pitch)
        assert c.roll_pitch() == pytest.approx((roll, pitch), abs=1e-12)
    # roll > 0 lifts the right side: rice runs left (-x); pitch > 0 lowers the user's side (+z).
    assert Control.from_roll_pitch(0.3, 0.0).apparent_gravity(G)[0] < 0
    assert Control.from_roll_pitch(0.0, 0.3).apparent_gravity(G)[2] > 0


def test_sideways_push_is_an_apparent_tilt():
    # Pan flat, accelerating toward -x: the rice feels a push toward +x (SPEC 1).
    c = Control(np.eye(3), (-G * math.tan(0.3), 0.0, 0.0))
    beta, alpha = c.tilt(G)
    assert beta == pytest.approx(0.3, abs=1e-12) and alpha == pytest.approx(0.0, abs=1e-12)


def test_accelerometer_at_rest_is_flat():
    c = Control.from_accelerometer(0.0, 0.0, 1.0)
    np.testing.assert_allclose(c.orientation, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(c.acceleration, 0.0, atol=1e-12)


@pytest.mark.parametrize("angle_deg", [10.0, 30.0, 60.0])
def test_accelerometer_roll_and_pitch(angle_deg):
    t = math.radians(angle_deg)
    # Right side down: the remote's x axis dips, M = (-sin, 0, cos); rice runs right (+x).
    c = Control.from_accelerometer(-math.sin(t), 0.0, math.cos(t))
    beta, alpha = c.tilt(G)
    assert beta == pytest.approx(t, abs=1e-9) and alpha == pytest.approx(0.0, abs=1e-9)
    assert wiimote_angles(-math.sin(t), 0.0, math.cos(t))[1] == pytest.approx(t, abs=1e-12)
    # Nose up: M = (0, sin, cos): the far side rises, rice runs toward the user (+z).
    c = Control.from_accelerometer(0.0, math.sin(t), math.cos(t))
    beta, alpha = c.tilt(G)
    assert beta == pytest.approx(t, abs=1e-9) and alpha == pytest.approx(math.pi / 2, abs=1e-9)
    assert wiimote_angles(0.0, math.sin(t), math.cos(t))[0] == pytest.approx(t, abs=1e-12)


def test_accelerometer_shaken_is_movement_not_tilt():
    # eq. (51): |M| > g means moved; the pan stays flat and the excess is its acceleration.
    c = Control.from_accelerometer(0.8, 0.0, 1.0)
    np.testing.assert_allclose(c.orientation, np.eye(3))
    np.testing.assert_allclose(c.acceleration, [0.8 * 9.80665, 0.0, 0.0], atol=1e-9)


def test_bad_controls_are_refused():
    with pytest.raises(ValueError):
        Control(np.eye(3) * 2, (0, 0, 0))
    with pytest.raises(ValueError):
        Control(np.eye(3), (math.nan, 0, 0))
    with pytest.raises(ValueError):
        Control.from_accelerometer(math.inf, 0, 1)
