# Hard class 2 (issue 28): a sphere on a 25° dive leg and one on a 25° climb leg, on the leg's line (0.5 m off).
# The horizontal fan sees only the slice at the vehicle's depth.
name: dive
surge_speed: 1.0
acceptance_radius: 8.0
safe_distance: 2.0
max_time: 585.0
start:
  position: [0.0, 0.0, 10.0]
  pitch: 0.0
  yaw: 0.0
waypoints:
- [10, 0, 10]
- [70, 0, 10]
- [130, 0, 38]
- [190, 0, 38]
- [250, 0, 10]
obstacles:
- center: [103.0, 0.5, 25.4]
  radius: 3.0
- center: [223.0, -0.5, 22.6]
  radius: 3.0
uncertainty: []
