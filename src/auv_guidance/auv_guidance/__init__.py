"""Waypoint path following guidance: path-frame errors, LOS and MPC kinematic laws, real-time obstacle penalty."""
