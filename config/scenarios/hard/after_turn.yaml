# Hard class 1 (issue 28): a sphere 8-15 m after each of three turns (60° right, 90° left, 120° right), 0.6-0.9 m off
# the new leg on the inside of the turn: the paper's Steps 3-5 choose the outside, the side with the smaller offset
# from the path, which the vehicle leaving the turn is farthest from.
name: after_turn
surge_speed: 1.0
acceptance_radius: 8.0
safe_distance: 2.0
max_time: 540.0
start:
  position: [0.0, 0.0, 20.0]
  pitch: 0.0
  yaw: 0.0
waypoints:
- [10, 0, 20]
- [60.0, 0.0, 20]
- [90.0, 51.962, 20]
- [141.962, 21.962, 20]
- [141.962, 81.962, 20]
obstacles:
- center: [65.307, 10.792, 20.0]
  radius: 2.5
- center: [98.36, 46.442, 20.0]
  radius: 3.0
- center: [141.062, 35.962, 20.0]
  radius: 2.0
uncertainty: []
