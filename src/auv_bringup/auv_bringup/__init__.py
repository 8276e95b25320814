"""Bringup of the auv-pathfollow graph: launcher, recorder, replay and report, and the bag format they share."""
