# Hard class 8 (issue 28): two contacts coming head-on down the leg at 0.3-0.35 m/s, each drifting sideways towards
# the path (0.05-0.06 m/s): the vehicle passes on the side the contact drifts towards.
name: head_on_drift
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
- [210, 0, 20]
obstacles:
- center: [200.0, -6.0, 20.0]
  radius: 3.0
  velocity: [-0.3, 0.05, 0.0]
- center: [230.0, 8.0, 20.0]
  radius: 2.5
  velocity: [-0.35, -0.06, 0.0]
uncertainty: []
