"""Named QoS profiles, chosen on purpose (docs/design.md §10)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from auv_common import interface

# The lockstep loop: every message must arrive, in order; a deep enough queue that no step is dropped.
# Transient local: discovery is pairwise, so a reader can match its writer a moment after the first
# message went out (two nodes started together may see each other only at the next discovery round);
# the writer then hands it the messages it missed instead of the loop stalling on a lost first step.
# A publisher into the loop must offer transient local too (a volatile writer does not match these
# readers).
# Depth: the loop's nodes answer every step before the next one comes, but the recorder is not in the loop;
# a reliable KEEP_LAST writer drops, for a reader that has fallen behind, the samples that left its history.
# With 100, three paper missions at once on two cores lost ~50 odometry and command messages of a bag
# (issue 12's session): 2000 is 40 s of odometry at 50 Hz of slack for the recorder.
LOCKSTEP_DEPTH = 2000
LOCKSTEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=LOCKSTEP_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /clock: reliable so that a lockstep recorder sees every tick; rclpy's own time source subscribes best
# effort, which a reliable publisher serves.
CLOCK = LOCKSTEP
# Published once and kept for late joiners (a viewer, the recorder): the path and the obstacles.
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /diagnostics: status for people and the launcher; reliable so that the mission-end status is not lost.
DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

# The heartbeats (interface.HEARTBEAT): reliable, on a writer of their own. Two a second per node; a reader that
# falls behind for 5 s still gets every one, and a lost one is followed by the next, which says the same and more.
HEARTBEAT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

# The profile each topic's publisher uses (what a recorder subscribes with and a bag offers on replay).
TOPIC_QOS = {
    interface.CLOCK: CLOCK,
    interface.ODOMETRY: LOCKSTEP,
    interface.SONAR: LOCKSTEP,
    interface.OBSTACLES: LATCHED,
    interface.PATH: LATCHED,
    interface.SETPOINT: LOCKSTEP,
    interface.PATH_ERROR: LOCKSTEP,
    interface.AVOIDANCE: LOCKSTEP,
    interface.ACTUATORS: LOCKSTEP,
    interface.ACTUATORS_COMMANDED: LOCKSTEP,
    interface.ATTITUDE_REFERENCE: LOCKSTEP,
    interface.DIAGNOSTICS: DIAGNOSTICS,
    interface.CONTACT: LOCKSTEP,  # rare events, none may be lost; a late joiner gets the ones it missed
    interface.CURRENT: LOCKSTEP,  # the truth current, one per step when there is a current: for analysis
    interface.HEARTBEAT: HEARTBEAT,
}
