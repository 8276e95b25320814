# Hard class 3 (issue 28): a 0.3 m/s current towards the north-east, and a sphere 18-20 m after each of two 90° turns,
# 0.8 m off the new leg. The current carries the vehicle off the leg on which the obstacle stands.
name: current_turn
surge_speed: 1.0
acceptance_radius: 8.0
safe_distance: 2.0
max_time: 480.0
start:
  position: [0.0, 0.0, 20.0]
  pitch: 0.0
  yaw: 0.0
waypoints:
- [10, 0, 20]
- [70, 0, 20]
- [70, 80, 20]
- [10, 80, 20]
obstacles:
- center: [69.2, 20.0, 20.0]
  radius: 3.0
- center: [52.0, 80.8, 20.0]
  radius: 3.0
uncertainty: []
current:
  velocity: [0.21, 0.21, 0.0]
