# Hard class 6 (issue 28): two spheres 22 m apart on one leg, 1 m left and 1 m right of it: avoided one at a time,
# the vehicle meets the second on its way back from the first.
name: two_in_a_row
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
- center: [50.0, -1.0, 20.0]
  radius: 3.0
- center: [72.0, 1.0, 20.0]
  radius: 3.0
uncertainty: []
