# A new user's check (issue 28): at 1.4 m/s, a 90° turn to the right in a 0.2 m/s current setting north-west, a
# sphere 14 m after the turn, 1 m outside the new leg.
name: fast_turn_current
surge_speed: 1.4
acceptance_radius: 8.0
safe_distance: 2.0
max_time: 300.0
start:
  position: [0.0, 0.0, 20.0]
  pitch: 0.0
  yaw: 0.0
waypoints:
- [10, 0, 20]
- [70, 0, 20]
- [70, 70, 20]
obstacles:
- center: [69.0, 14.0, 20.0]
  radius: 3.0
current:
  velocity: [0.1414, -0.1414, 0.0]
uncertainty: []
