"""The sonar's rules, ROS-free (docs/design.md §5, §10): the port the ``sonar`` node drives.

Event-driven on odometry: when a scan is due at an odometry's stamp (:class:`~auv_sonar.sonar.ScanSchedule`),
the beam fan is cast from that pose and emitted on /auv/sonar with the same stamp, so the lockstep loop stays
deterministic. A rejected odometry is counted and does not scan. The ground-truth obstacles go out once, at
the start, on /auv/obstacles (transient local) for viewers; moving obstacles are cast where they are at the
scan's stamp, and go out again with every scan, stamped with it, where the scan found them.
"""

from __future__ import annotations

import time

from auv_common import interface
from auv_common.interface import NANOSECONDS
from auv_common.port import OK, WARN, Action, Emit, Log, Status
from auv_common.settings import ConfigurationError
from auv_model.world import ObstacleWorld, WorldParameters
from auv_sonar.sonar import ScanSchedule, Sonar, SonarSettings

# the node's parameters: (dataclass, name prefix), declared in this order; configure() builds the node's
# core from them -- auv-launch runs both before it starts the node
PARAMETER_GROUPS = ((SonarSettings, ""), (WorldParameters, ""))


def configure(settings: SonarSettings, world: WorldParameters) -> tuple[Sonar, ObstacleWorld]:
    """The sonar and its world from the node's parameters (no rclpy); ConfigurationError when they do not fit."""
    try:
        return Sonar(settings), world.world()
    except ValueError as exc:
        raise ConfigurationError(str(exc)) from None


class SonarPort:
    """The sonar node's rules over :class:`~auv_sonar.sonar.Sonar`."""

    def __init__(self, settings: SonarSettings, world: WorldParameters) -> None:
        self.sonar, self.world = configure(settings, world)
        self.schedule = ScanSchedule(round(settings.scan_period * NANOSECONDS))
        self.scans = 0
        self.answered_ns = -1  # the stamp of the last scan (the heartbeat's)
        self.rejected_odometry = 0
        self.scan_time_ms = 0.0

    def initial(self) -> list[Action]:
        """The obstacles, once, for viewers (the payload is the world; auv_common.wire draws it)."""
        return [Emit(interface.OBSTACLES, 0, self.world)]

    def on_odometry(self, t_ns: int, state: tuple[float, ...] | Exception, now: float) -> list[Action]:
        if isinstance(state, Exception):
            self.rejected_odometry += 1
            return [Log("warn", f"ignored odometry at t = {t_ns / NANOSECONDS:.2f} s: {state}", "rejected"),
                    self.diagnostics(t_ns)]
        if not self.schedule.due(t_ns):
            return []
        north, east, depth, pitch, yaw, *_ = state
        started = time.perf_counter()
        world = self.world.at(t_ns / NANOSECONDS)
        ranges = self.sonar.scan(world, north, east, depth, yaw, pitch)
        s = self.sonar.settings
        # the fan's frame: the body's when it is fixed to the hull (it pitches with it), the body levelled else
        frame = interface.BODY_FRAME if s.mount == "body" else interface.SONAR_FRAME
        scan = Emit(interface.SONAR, t_ns, (ranges, s.beam_spacing, s.range_min, s.range_max, s.scan_period, frame))
        self.scan_time_ms = (time.perf_counter() - started) * 1e3
        self.scans += 1
        self.answered_ns = t_ns
        # moving obstacles: their markers where the scan found them, for viewers and for the report's clearance
        moved = [Emit(interface.OBSTACLES, t_ns, world)] if self.world.moving else []
        return [scan, *moved, self.diagnostics(t_ns)]

    def heartbeat_values(self) -> tuple[tuple[str, object], ...]:
        """What the node's heartbeat carries (docs/design.md §10): the stamp of the last scan."""
        return ((interface.HEARTBEAT_ANSWERED, self.answered_ns),)

    def diagnostics(self, t_ns: int) -> Emit:
        return Emit(interface.DIAGNOSTICS, t_ns, Status(interface.SONAR_STATUS, "scanning", (
            ("scans", self.scans),
            ("rejected_odometry", self.rejected_odometry),
            ("obstacles", len(self.world)),
            ("scan_time_ms", self.scan_time_ms),
            ("mount", self.sonar.settings.mount),
        ), WARN if self.rejected_odometry else OK))
