# A new user's check (issue 28): a 75° turn to the left, a sphere 10 m after it, 0.7 m inside the new leg.
name: hook_left
surge_speed: 1.0
acceptance_radius: 8.0
safe_distance: 2.0
max_time: 300.0
start:
  position: [0.0, 0.0, 15.0]
  pitch: 0.0
  yaw: 0.0
waypoints:
- [10, 0, 15]
- [70, 0, 15]
- [85.529, -57.956, 15]
obstacles:
- center: [71.912, -9.84, 15.0]
  radius: 2.5
uncertainty: []
