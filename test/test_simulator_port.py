"""The simulator's lockstep rules through its port, without a process or rclpy (auv_sim.simulator_port)."""

from __future__ import annotations

import pytest

from auv_common import interface
from auv_common.messages import MessageError
from auv_common.port import EXIT_COLLISION, EXIT_FAILURE, EXIT_OK, Log, Stop, emitted
from auv_model.hull import HullSettings
from auv_model.remus100 import Remus100
from auv_model.world import WorldParameters
from auv_sim.simulation import SimulationSettings
from auv_sim.simulator_port import GraphCounts, LoopSettings, SimulatorPort, configure

STEP_NS = 20_000_000
WIRED = GraphCounts(odometry_subscribers=3, clock_subscribers=1, command_publishers=1)
CRUISE = (60.0, 0.0, 0.0)  # n_p (rad/s), δ_s, δ_r: a steady command


def simulator_port(now: float = 0.0, world: WorldParameters | None = None, **loop) -> SimulatorPort:
    loop_settings = LoopSettings(**loop)
    hull = HullSettings()
    simulation = configure(loop_settings, SimulationSettings(), world or WorldParameters(), hull, Remus100())
    return SimulatorPort(loop_settings, simulation, hull, now)


def started(port: SimulatorPort, now: float = 0.0) -> list:
    actions = port.on_watchdog(now, WIRED)
    assert port.started
    return actions


def stops(actions: list) -> list[Stop]:
    return [a for a in actions if isinstance(a, Stop)]


def test_the_start_waits_for_the_launchers_start_and_the_matched_graph_then_publishes_clock_and_odometry_at_zero():
    port = simulator_port(wait_for_start=True, min_clock_subscribers=1)
    assert port.on_watchdog(0.1, WIRED) == [] and not port.started  # no /auv/start yet
    port.on_start()
    assert port.on_watchdog(0.2, GraphCounts(3, 0, 1)) == [] and not port.started  # the recorder's /clock missing
    actions = port.on_watchdog(0.3, WIRED)
    assert [(e.topic, e.t_ns) for e in emitted(actions)][:2] == [(interface.CLOCK, 0), (interface.ODOMETRY, 0)]


def test_a_graph_not_wired_within_startup_timeout_stops_with_exit_1_naming_what_is_missing():
    port = simulator_port(startup_timeout=1.0)
    assert port.on_watchdog(0.5, GraphCounts(0, 0, 1)) == []
    (stop,) = stops(port.on_watchdog(1.5, GraphCounts(0, 0, 1)))
    assert stop.code == EXIT_FAILURE and "startup_timeout = 1 s" in stop.text and "/auv/odom subscriber" in stop.text
    assert port.on_watchdog(2.0, WIRED) == [] and not port.started  # it is over


def test_only_the_command_stamped_with_the_current_step_takes_it_and_time_only_moves_forward():
    port = simulator_port()
    started(port)
    assert port.on_command(STEP_NS, CRUISE, 0.1) == []  # stamped ahead: stale
    actions = port.on_command(0, CRUISE, 0.1)
    assert [(e.topic, e.t_ns) for e in emitted(actions)][:2] == [(interface.CLOCK, STEP_NS),
                                                                 (interface.ODOMETRY, STEP_NS)]
    assert port.on_command(0, CRUISE, 0.2) == []  # the same step again: stale, time does not go back
    assert port.simulation.time_ns == STEP_NS and port.stale_commands == 2


def test_a_command_before_the_start_is_stale():
    port = simulator_port()
    assert port.on_command(0, CRUISE, 0.0) == [] and port.stale_commands == 1 and port.simulation.time_ns == 0


def test_a_rejected_command_is_as_if_it_had_not_come_and_the_step_still_waits_for_a_valid_one():
    port = simulator_port(command_timeout=1.0)
    started(port)
    actions = port.on_command(0, MessageError("actuator command holds a non-finite value"), 0.9)
    assert emitted(actions) == [] and port.simulation.time_ns == 0 and port.simulation.rejected_commands == 1
    assert [a.level for a in actions if isinstance(a, Log)] == ["warn"]
    # it did not reset command_timeout: the wait counts from the start
    (stop,) = stops(port.on_watchdog(1.05, WIRED))
    assert stop.code == EXIT_FAILURE and "no actuator command" in stop.text and "t = 0.00 s" in stop.text


def test_a_stale_command_does_not_reset_the_command_timeout_but_a_valid_one_does():
    port = simulator_port(command_timeout=1.0)
    started(port)
    port.on_command(STEP_NS * 7, CRUISE, 0.8)  # stale
    assert stops(port.on_watchdog(1.01, WIRED))
    port = simulator_port(command_timeout=1.0)
    started(port)
    port.on_command(0, CRUISE, 0.8)
    assert port.on_watchdog(1.01, WIRED) == []
    (stop,) = stops(port.on_watchdog(1.81, WIRED))
    assert "t = 0.02 s" in stop.text


def test_at_max_time_the_last_state_is_published_then_the_run_stops_with_exit_0_and_nothing_moves_it():
    port = simulator_port(max_time=0.06)
    started(port)
    for k in range(2):
        assert not stops(port.on_command(k * STEP_NS, CRUISE, 0.0))
    actions = port.on_command(2 * STEP_NS, CRUISE, 0.0)
    assert emitted(actions, interface.ODOMETRY)[0].t_ns == 3 * STEP_NS
    assert isinstance(actions[-1], Stop) and actions[-1].code == EXIT_OK and "max_time = 0.06 s" in actions[-1].text
    assert port.on_command(3 * STEP_NS, CRUISE, 0.0) == [] and port.simulation.time_ns == 3 * STEP_NS


def test_diagnostics_come_every_diagnostics_period_of_simulation_time():
    port = simulator_port(diagnostics_period=0.1)
    actions = started(port)
    for k in range(10):
        actions += port.on_command(k * STEP_NS, CRUISE, 0.0)
    stamps = [e.t_ns for e in emitted(actions, interface.DIAGNOSTICS)]
    assert stamps == [0, 5 * STEP_NS, 10 * STEP_NS]
    assert emitted(actions, interface.DIAGNOSTICS)[0].payload.name == interface.SIMULATOR_STATUS


@pytest.mark.parametrize("contact_action", ["stop", "continue"])
def test_a_contact_is_emitted_with_its_diagnostics_and_stops_the_run_unless_told_to_continue(contact_action):
    # a sphere around the start: the hull touches it at once
    world = WorldParameters(sphere_centers=[1.0, 0.0, 0.0], sphere_radii=[2.0])
    port = simulator_port(world=world, contact_action=contact_action)
    actions = started(port)
    (marker,) = emitted(actions, interface.CONTACT)
    assert marker.payload[0] == 1 and "collision with obstacle 1" in marker.payload[3]
    statuses = [e.payload for e in emitted(actions, interface.DIAGNOSTICS)]
    assert any(s.name == interface.CONTACT_STATUS for s in statuses)
    if contact_action == "stop":
        assert actions[-1] == Stop(EXIT_COLLISION, marker.payload[3])
        assert port.on_command(0, CRUISE, 0.0) == []
    else:
        assert not stops(actions) and [a.level for a in actions if isinstance(a, Log)] == ["error"]
        assert emitted(port.on_command(0, CRUISE, 0.0), interface.ODOMETRY)


def test_in_real_time_a_command_is_held_and_each_pace_tick_integrates_with_the_latest_one():
    port = simulator_port(realtime_rate=1.0)
    started(port)
    assert port.on_command(123 * STEP_NS, CRUISE, 0.1) == []  # any stamp: held, not a step
    assert port.simulation.time_ns == 0 and port.simulation.held_command.propeller_speed == CRUISE[0]
    assert emitted(port.on_pace(), interface.ODOMETRY)[0].t_ns == STEP_NS
    port.on_command(0, MessageError("bad"), 0.2)  # rejected: the last valid one stays held
    assert port.simulation.held_command.propeller_speed == CRUISE[0]
