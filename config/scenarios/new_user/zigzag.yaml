# A new user's check (issue 28): a 110° turn to the right with a vertical cylinder 12 m after it on the new leg,
# then a 60° turn to the left with a box 9 m after it, 0.5 m right of the leg.
name: zigzag
surge_speed: 1.0
acceptance_radius: 8.0
safe_distance: 2.0
max_time: 400.0
start:
  position: [0.0, 0.0, 20.0]
  pitch: 0.0
  yaw: 0.0
waypoints:
- [10, 0, 20]
- [60, 0, 20]
- [39.479, 56.382, 20]
- [78.046, 102.344, 20]
obstacles:
- shape: cylinder
  center: [55.896, 11.276]
  radius: 2.0
  top: 5.0
  bottom: 40.0
- shape: box
  center: [44.881, 63.597, 20.0]
  size: [3.0, 3.0, 8.0]
uncertainty: []
