"""Prestero's own acceptance checks of the REMUS 100 plant (docs/design.md §2, §9) and the sign conventions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_model.remus100 import Remus100
from auv_model.state import Actuators, VehicleState
from auv_sim.plant import Plant

STEP_NS = 20_000_000  # the dynamics controller's 0.02 s
FULL_SPEED = 157.08   # 1500 rpm in rad/s
THETA, PSI, U, V, W, Q, R = 3, 4, 5, 6, 7, 8, 9


def run(plant: Plant, seconds: float, command, x: np.ndarray | None = None) -> np.ndarray:
    """Step the plant for ``seconds`` with ``command(x)`` evaluated every 0.02 s."""
    x = VehicleState().as_array() if x is None else x
    for k in range(round(seconds / 0.02)):
        x = plant.advance(x, command(x), k * STEP_NS, STEP_NS)
    return x


def level(propeller: float, rudder: float = 0.0):
    """Propeller and rudder held; the stern planes hold the vehicle level (δ_s = 2θ + 2q).

    REMUS is statically unstable in pitch at speed (the Munk moment M_uw = +24 beats the hydrostatic
    restoring moment z_g W), so with the planes fixed at zero it porpoises; Prestero's straight-run and
    turning checks are for the vehicle held level, as it is in his trials.
    """
    return lambda x: Actuators(propeller, 2.0 * x[THETA] + 2.0 * x[Q], rudder)


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant()


def test_full_propeller_straight_ahead_settles_at_prestero_speed(plant):
    x = run(plant, 150.0, level(FULL_SPEED))
    assert 1.54 <= x[U] <= 1.55
    assert abs(x[THETA]) < 1e-3 and abs(x[V]) < 1e-9


def test_four_degree_rudder_at_full_propeller_gives_prestero_turn_rate(plant):
    x = run(plant, 150.0, level(FULL_SPEED, math.radians(4.0)))
    yaw_rate_deg = math.degrees(x[R])
    assert -10.5 <= yaw_rate_deg <= -8.0  # positive rudder turns to port; Prestero measured 9.5 °/s


def test_trim_propeller_speed_for_one_metre_per_second():
    vehicle = Remus100()
    assert vehicle.trim_propeller_speed(1.0) == pytest.approx(101.6, abs=0.1)
    x = run(Plant(vehicle), 120.0, level(vehicle.trim_propeller_speed(1.0)))
    assert x[U] == pytest.approx(1.0, abs=1e-3)


def test_full_opposite_rudder_stops_a_full_rudder_turn(plant):
    trim = Remus100().trim_propeller_speed(1.0)
    cruising = run(plant, 60.0, level(trim))
    turning = run(plant, 40.0, level(trim, math.radians(25.0)), cruising)
    assert math.degrees(turning[R]) < -5.0  # a steady port turn
    radius = turning[U] / abs(turning[R])
    assert 3.0 < radius < 8.0  # docs/design.md §9: about 5 m at full rudder and 1 m/s
    x, stopped_after = turning, None
    for k in range(round(15.0 / 0.02)):
        x = plant.advance(x, level(trim, math.radians(-25.0))(x), k * STEP_NS, STEP_NS)
        if x[R] >= 0.0:
            stopped_after = k * 0.02
            break
    assert stopped_after is not None and stopped_after < 5.0


def test_positive_rudder_turns_the_nose_to_port(plant):
    cruising = run(plant, 60.0, level(101.6))
    x = run(plant, 2.0, lambda x: Actuators(101.6, 0.0, math.radians(10.0)), cruising)
    assert x[R] < 0.0 and x[PSI] < 0.0


def test_positive_stern_plane_pitches_the_nose_down(plant):
    cruising = run(plant, 60.0, level(101.6))
    x = run(plant, 1.0, lambda x: Actuators(101.6, math.radians(10.0), 0.0), cruising)
    assert x[Q] < 0.0 and x[THETA] < cruising[THETA]


def test_initial_pitch_at_rest_returns_towards_level(plant):
    start = VehicleState(pitch=0.3).as_array()
    x = run(plant, 3.0, lambda x: Actuators(), start)
    assert x[THETA] < 0.3 - 0.01
    q_at_start = plant.advance(start, Actuators(), 0, STEP_NS)[Q]
    assert q_at_start < 0.0  # the restoring moment −z_g W sin θ acts at once


def test_actuators_saturate_to_the_limits():
    vehicle = Remus100()
    applied = Actuators(1e6, 3.0, -3.0).saturated(vehicle)
    assert applied == Actuators(vehicle.max_propeller_speed, vehicle.fin_limit, -vehicle.fin_limit)
    assert Actuators(-50.0, 0.1, 0.1).saturated(vehicle).propeller_speed == 0.0
    x0 = VehicleState(surge=1.0).as_array()
    plant = Plant(vehicle)
    over = plant.advance(x0, Actuators(101.6, 0.0, 2.0), 0, STEP_NS)
    at_limit = plant.advance(x0, Actuators(101.6, 0.0, vehicle.fin_limit), 0, STEP_NS)
    assert np.array_equal(over, at_limit)
