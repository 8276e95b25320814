# Moving contacts (issue 17): one leg north at 10 m depth. Contact 1 crosses the leg from west to east at
# 0.5 m/s and stands on it, at ξ = 100 m, just when the vehicle arrives there; contact 2 comes down the leg
# head-on at 0.3 m/s, 1 m east of it. Each centre is its position at t = 0. The guidance sees them only through
# the sonar, and estimates their motion from its scans (docs/avoidance.md, "Moving contacts").
name: crossing
surge_speed: 1.0          # u_d, m/s
acceptance_radius: 10.0   # R_k, m
safe_distance: 2.0        # y_es, m
max_time: 400.0           # s
start: {position: [0.0, 0.0, 10.0], pitch: 0.0, yaw: 0.0}
waypoints: [[20, 0, 10], [300, 0, 10]]
obstacles:
  - {center: [100, -52.5, 10], radius: 3, velocity: [0.0, 0.5, 0.0]}
  - {center: [250, 1, 10], radius: 3, velocity: [-0.3, 0.0, 0.0]}
