# A new user's scenario (issue 12): a 4-waypoint square at 20 m depth, three spheres on the legs, the
# second 30 m after a turn. With the obstacle penalty released on a single scan, MPC+SMC with a 20-step
# horizon drove through the second sphere; run it with
#   auv-launch --scenario config/scenarios/square20.yaml --method mpc_smc --set guidance.mpc.prediction_horizon=20
name: square20
surge_speed: 1.0
acceptance_radius: 8.0
safe_distance: 2.0
max_time: 400.0
start: {position: [0.0, 0.0, 20.0], pitch: 0.0, yaw: 0.0}
waypoints: [[10, 0, 20], [70, 0, 20], [70, 60, 20], [10, 60, 20]]
obstacles:
  - {center: [40, 0.5, 20], radius: 4}
  - {center: [70, 30, 20], radius: 3}
  - {center: [40, 59, 20], radius: 5}
uncertainty: []
