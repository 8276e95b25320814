# Hard class 7 (issue 28): sphere A on the leg, passed on its right (the vehicle ~6.5 m right of the path); sphere B
# 18 m on, 1.2 m right of the path: Steps 3-5, measured from the path, say pass B on its left, across its front.
name: release_cross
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
- center: [50.0, -0.5, 20.0]
  radius: 4.0
- center: [68.0, 1.2, 20.0]
  radius: 2.5
uncertainty: []
