# Hard class 5 (issue 28): a sphere on the leg; a smaller one 26 m on, 3.5 m right of the path: clear of the path
# itself, it stands in the corridor the vehicle crosses on its way back from the offset. The paper's rule latches the
# first on its left from its first scan, so the class shows only with MPC+SMC, whose return overshoots (0.86 m).
name: return_corridor
surge_speed: 1.0
acceptance_radius: 8.0
safe_distance: 2.0
max_time: 360.0
start:
  position: [0.0, 0.0, 20.0]
  pitch: 0.0
  yaw: 0.0
waypoints:
- [10, 0, 20]
- [150, 0, 20]
obstacles:
- center: [50.0, -0.3, 20.0]
  radius: 4.0
- center: [76.0, 3.5, 20.0]
  radius: 2.0
uncertainty: []
