"""The Fast DDS profile that auv-launch gives its nodes and auv-replay itself (docs/design.md §10).

A reliable reader acknowledges a sample, and asks again for one it lost, only in answer to its writer's
heartbeat. A writer piggybacks a heartbeat on its data only every so many samples of its history (a deep
lockstep history: rarely), so the last samples of a run wait for the periodic heartbeat, every 3 s by
default. Measured here (2026-12-19, Fast DDS 2.14.5): a writer of depth 50 waited 2.7 s for the
acknowledgement of a lone message, with this profile 0.106 s. The simulator waits for the acknowledgement of
its last messages before it ends (auv_sim.simulator_node.FINAL_ACK_TIMEOUT), and auv-replay for that of the
last messages it plays, so each run ended ~3 s later than it needed to.

Fast DDS 2.x reads the file named by FASTRTPS_DEFAULT_PROFILES_FILE (FASTDDS_DEFAULT_PROFILES_FILE is Fast
DDS 3's name, ignored by 2.x). Both are set; a profile file of the user's own, named by either, is left as it is.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator, MutableMapping
from pathlib import Path

HEARTBEAT_PERIOD_NS = 100_000_000
# the participant's periodic announcement (Fast DDS: 3 s): a participant whose first announcements were missed is
# discovered at the next one. Measured here (2026-12-24): an auv-replay of a 2 s bag into a subscriber of another
# process matched it within 0.3 s in 7 of 10 runs, and in the other 3 only after 1.4-2.7 s or not before the bag
# had played (its --wait is 2 s): a subscriber then lost some or all of the bag. With both participants
# announcing every 0.5 s, 12 of 12 matched within 0.8 s.
ANNOUNCEMENT_PERIOD_NS = 500_000_000
PROFILE = f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- written by auv-launch / auv-replay (auv_bringup.dds_profile) -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="auv_pathfollow_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>{ANNOUNCEMENT_PERIOD_NS}</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="auv_pathfollow_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>{HEARTBEAT_PERIOD_NS}</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""
VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
FILE_NAME = "fastdds.xml"


def users_profile(env: MutableMapping[str, str]) -> str | None:
    """The profile file the user named, if any."""
    return next((env[variable] for variable in VARIABLES if env.get(variable)), None)


def apply(env: MutableMapping[str, str], directory: Path) -> Path | None:
    """Write PROFILE into ``directory`` and name it in ``env`` (a copy of os.environ, or os.environ itself
    before the first DDS participant of the process is made); None, and ``env`` unchanged, if the user has a
    profile file. OSError if the file cannot be written."""
    if users_profile(env):
        return None
    path = (directory / FILE_NAME).resolve()
    path.write_text(PROFILE)
    for variable in VARIABLES:
        env[variable] = str(path)
    return path


def environment(directory: Path) -> dict[str, str]:
    """os.environ with the profile applied (for the processes a launcher starts)."""
    env = dict(os.environ)
    apply(env, directory)
    return env


@contextlib.contextmanager
def for_this_process() -> Iterator[None]:
    """The profile in os.environ while the block makes the process's first DDS participant (which reads it
    then), in a directory of its own; afterwards the environment and the disk are as they were."""
    before = {variable: os.environ.get(variable) for variable in VARIABLES}
    with tempfile.TemporaryDirectory(prefix="auv-dds-profile-") as directory:
        apply(os.environ, Path(directory))
        try:
            yield
        finally:
            for variable, value in before.items():
                if value is None:
                    os.environ.pop(variable, None)
                else:
                    os.environ[variable] = value
