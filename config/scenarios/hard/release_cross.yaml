# Hard class 7 (issue 28): sphere A on the leg; sphere B 18 m on, 1.2 m right of the path. Meant: A passed on its
# right (the vehicle ~6.5 m right), then Steps 3-5, measured from the path, pass B on its left, across its front. As
# drawn, the paper's rule latches A on its LEFT from its first 3-beam scan at 46 m (hits at y_ec -2.4..+2.4 m), so B
# is on the side the vehicle is on and the class does not show (1.55-1.85 m; docs/avoidance.md, "The hard classes").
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
