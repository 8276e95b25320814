# Hard class 4 (issue 28): a box 12 m after a 90° turn, 0.5 m off the new leg; a vertical cylinder 12 m before the
# next waypoint and a box 10 m after it. A box's corner is where a circle's edge would not be.
name: box_turn
surge_speed: 1.0
acceptance_radius: 8.0
safe_distance: 2.0
max_time: 460.0
start:
  position: [0.0, 0.0, 20.0]
  pitch: 0.0
  yaw: 0.0
waypoints:
- [10, 0, 20]
- [70, 0, 20]
- [70, 70, 20]
- [10, 70, 20]
obstacles:
- shape: box
  center: [69.5, 12.0, 20.0]
  size: [4.0, 4.0, 6.0]
- shape: cylinder
  center: [69.4, 58.0]
  radius: 2.5
  top: 0.0
  bottom: 50.0
- shape: box
  center: [60.0, 69.2, 20.0]
  size: [5.0, 3.0, 6.0]
uncertainty: []
