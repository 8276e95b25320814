"""The Fast DDS profile auv-launch gives its nodes (auv_bringup/dds_profile.py, docs/design.md §10): a writer's
heartbeat every 0.1 s, so that the last messages of a run are acknowledged at once instead of ~3 s later."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from auv_bringup import dds_profile
from auv_bringup.launch_processes import node_environment

from conftest import next_domain_id

# One reliable depth-50 writer (as /diagnostics) and its reader in another process; the writer prints how long
# the acknowledgement of each of three lone messages took.
READER = """
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
rclpy.init()
node = Node("reader")
profile = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
node.create_subscription(String, "/profile_probe", lambda m: None, profile)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""
WRITER = """
import time
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
rclpy.init()
node = Node("writer")
pub = node.create_publisher(String, "/profile_probe", QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
deadline = time.monotonic() + 20
while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
    time.sleep(0.05)
time.sleep(0.5)
for _ in range(3):
    pub.publish(String(data="x"))
    start = time.monotonic()
    pub.wait_for_all_acked(Duration(seconds=6))
    print(round(time.monotonic() - start, 3), flush=True)
    time.sleep(0.2)
"""


def acknowledgement_times(env: dict[str, str]) -> list[float]:
    env = dict(env, ROS_DOMAIN_ID=str(next_domain_id()))
    reader = subprocess.Popen([sys.executable, "-c", READER], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        done = subprocess.run([sys.executable, "-c", WRITER], env=env, capture_output=True, text=True, timeout=60)
    finally:
        os.killpg(reader.pid, 9)
        reader.wait()
    assert done.returncode == 0, done.stderr
    return [float(line) for line in done.stdout.split()]


def test_the_launchers_nodes_get_the_short_heartbeat_and_a_users_own_profile_is_left_alone(tmp_path, monkeypatch):
    for variable in dds_profile.VARIABLES:
        monkeypatch.delenv(variable, raising=False)
    env = node_environment(tmp_path)
    profile = tmp_path / dds_profile.FILE_NAME
    assert all(env[variable] == str(profile.resolve()) for variable in dds_profile.VARIABLES)
    assert "<heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec>" in profile.read_text()
    # the middleware reads it: a lone message is acknowledged within a few 0.1 s heartbeats (0.106 s measured),
    # not at the default 3 s one, which the same probe without the profile shows (2.0-3.0 s measured; the
    # first wait depends on the heartbeat's phase, the next ones come 2.8 s after the last): the test can tell
    # the two apart
    assert max(acknowledgement_times(env)) < 1.0
    assert max(acknowledgement_times(dict(os.environ))) > 1.5
    # a profile of the user's, under either name, is theirs
    for variable in dds_profile.VARIABLES:
        monkeypatch.setenv(variable, "/theirs.xml")
        # (and the launcher's pid, with which its nodes end: auv_common.node_main.end_with_launcher, and the run's
        # own token, which their heartbeats carry: a new one for every run)
        env = node_environment(tmp_path / "other")
        token = env.pop("AUV_LAUNCH_ID")
        assert env == dict(os.environ) | {"AUV_LAUNCHER_PID": str(os.getpid())}
        assert token.startswith(f"{os.getpid()}-") and token != node_environment(tmp_path / "again")["AUV_LAUNCH_ID"]
        monkeypatch.delenv(variable)


def test_a_profile_that_cannot_be_written_is_one_line(tmp_path, monkeypatch):
    from auv_bringup.launch_errors import LaunchError

    for variable in dds_profile.VARIABLES:
        monkeypatch.delenv(variable, raising=False)
    with pytest.raises(LaunchError, match="cannot write .*fastdds.xml"):
        node_environment(tmp_path / "missing")
