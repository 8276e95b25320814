"""Lockstep step rate of the simulator node against a trivial command publisher (two processes).

The publisher answers every /auv/odom with a JointState stamped the same time, as the controller will;
so the figure is the DDS round trip plus the simulator's own work per 0.02 s step.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from auv_bringup.graph import package_executable
from auv_common import interface, qos
from auv_common.ament import executable_path
from auv_common.messages import joint_state_message, ns_from_stamp

STEPS = int(os.environ.get("BENCH_STEPS", 5000))
DOMAIN = int(os.environ.get("BENCH_DOMAIN", 97))
PARAMS = Path(__file__).resolve().parents[1] / "config" / "params.yaml"


def main() -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    launched = time.perf_counter()
    sim = subprocess.Popen([executable_path(*package_executable("simulator")), "--ros-args",
                            "--params-file", str(PARAMS)], env=env, stderr=subprocess.DEVNULL, start_new_session=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    node = rclpy.create_node("bench_commander", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    publisher = node.create_publisher(JointState, interface.ACTUATORS, qos.LOCKSTEP)
    stamps: list[float] = []

    def answer(msg: Odometry) -> None:
        stamps.append(time.perf_counter())
        publisher.publish(joint_state_message(101.6, 0.0, 0.01, ns_from_stamp(msg.header.stamp)))

    node.create_subscription(Odometry, interface.ODOMETRY, answer, qos.LOCKSTEP)
    try:
        while not stamps:
            executor.spin_once(timeout_sec=0.01)
        first = stamps[0] - launched
        while len(stamps) < STEPS + 1:
            executor.spin_once(timeout_sec=1.0)
        wall = stamps[-1] - stamps[0]
        print(f"simulator lockstep: {STEPS} steps in {wall:.2f} s = {STEPS / wall:,.0f} steps/s, "
              f"{wall / STEPS * 1e3:.3f} ms per step, {0.02 * STEPS / wall:,.1f}× real time; "
              f"first odometry {first:.2f} s after launch")
    finally:
        os.killpg(sim.pid, signal.SIGINT)
        sim.wait(timeout=10)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


if __name__ == "__main__":
    sys.exit(main())
