name: paper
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
