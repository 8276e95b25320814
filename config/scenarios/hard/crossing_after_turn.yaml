# Hard class 9 (issue 28): a contact crossing the leg after a 90° turn, timed to stand on the leg when the vehicle
# gets there, and a box coming head-on down the last leg, on it. A check of the default rule's mechanisms -- a moving
# contact passed behind (on the side it leaves), a box's motion measured by registering its faces scan to scan --
# more than a class: the paper's rule passes it too, short of y_es (1.8-2.0 m; docs/avoidance.md).
name: crossing_after_turn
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
- center: [28.0, 35.0, 20.0]
  radius: 2.5
  velocity: [0.4, 0.0, 0.0]
- shape: box
  center: [-10.0, 71.5, 20.0]
  size: [4.0, 3.0, 6.0]
  velocity: [0.25, 0.0, 0.0]
uncertainty: []
