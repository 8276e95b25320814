# The paper's path and obstacles in an ocean current (issue 17): 0.3 m/s towards east, across the paper's
# north-south legs, with a slow Gauss-Markov wander. The paper's laws leave a cross-track bias on those legs
# (about Δψ·v_c/u ≈ 3 m with LOS, 5.3 m·v_c/u ≈ 1.6 m with the MPC, docs/design.md §11); auv-report judges
# it by the general verdicts, not by the paper's claims (the paper's water is still).
name: paper_current
surge_speed: 1.0          # u_d, m/s
acceptance_radius: 10.0   # R_k, m
safe_distance: 2.0        # y_es, m
max_time: 600.0           # s
start: {position: [0.0, 0.0, 0.0], pitch: 0.0, yaw: 0.0}
waypoints: [[10, 0, 0], [10, 30, 4], [-50, 30, 12], [-50, -30, 20], [10, -30, 28],
            [40, -30, 28], [100, 30, 28], [130, 30, 28], [130, -30, 28], [100, -30, 28]]
obstacles:
  - {center: [72, 0, 28], radius: 5}
  - {center: [136, 0, 28], radius: 5}
uncertainty:
  - {start: 0, end: 150, scale: 1.2}
  - {start: 250, end: 430, scale: 0.8}
current:
  velocity: [0.0, 0.3, 0.0]
  gauss_markov: {time_constant: 120.0, sigma: 0.02, seed: 7}
