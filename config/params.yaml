# ROS 2 params file of the auv-pathfollow graph: one section per node (docs/design.md §8, §9, §10).
# The launcher adds the scenario's values (start, waypoints, obstacles, uncertainty) on top of this file;
# every node also runs from it alone: ros2 run auv_sonar sonar --ros-args --params-file config/params.yaml
# The simulator and the controller also load the vehicle's coefficients, config/vehicle/remus100.yaml, as a second
# params file (its comment says how); auv-launch gives them both its values (--vehicle).
# Every value here mirrors a dataclass default in the package that declares it (a test checks that), and
# every parameter is declared read-only with its range; an unknown key stops the node with exit code 2.
# Floats are written as floats (2.0, not 2): an integer is accepted for a float parameter, but not elsewhere.

simulator:
  ros__parameters:
    use_sim_time: false  # the simulator owns /clock: it must be false here
    realtime_rate: 0.0  # ×, 0: lockstep; > 0: paced at this multiple of real time
    command_timeout: 10.0  # s (wall), longest wait for an actuator command before failing
    startup_timeout: 30.0  # s (wall), longest wait for the graph before the first step
    min_odometry_subscribers: 1  # subscribers /auv/odom must have before the first step
    min_clock_subscribers: 0  # subscribers /clock must have before the first step (the launcher counts the nodes on sim time and the recorder)
    wait_for_start: false  # also wait for the launcher's /auv/start (it sends it once every node's endpoints are discovered, so that no first message is lost)
    max_time: 0.0  # s, stop (exit 0) at this simulation time; 0: run until stopped
    diagnostics_period: 1.0  # s, simulation time between /diagnostics messages
    contact_action: stop  # when the hull touches an obstacle: 'stop' (exit code 3, a failed mission) or 'continue' (count the contacts and go on)
    step_period: 0.02  # s, command period: the dynamics controller's rate, one lockstep step
    integration_step: 0.01  # h, s, fixed RK4 step; divides step_period
    initial_position: [0.0, 0.0, 0.0]  # ξ, η, ζ, m, start position in world_ned
    initial_pitch: 0.0  # θ, rad, start pitch
    initial_yaw: 0.0  # ψ, rad, start yaw
    uncertainty_start: []  # s, start of each uncertainty window
    uncertainty_end: []  # s, end of each uncertainty window
    uncertainty_scale: []  # 1 + ε, hydrodynamic coefficient scale in each window
    # the ocean current (the launcher fills it from the scenario's current; docs/design.md §2)
    current_velocity: [0.0, 0.0, 0.0]  # v_c, m/s, mean ocean current over ground in world_ned (ξ, η, ζ); the hydrodynamics act on the velocity relative to it
    current_time_constant: 0.0  # T_c, s, time constant of the current's first-order Gauss-Markov deviation per axis (0: a constant current)
    current_sigma: 0.0  # σ_c, m/s, stationary standard deviation of that deviation (0: none)
    current_seed: 0  # seed of the current's Gauss-Markov generator
    # the obstacles, ground truth for the contact check (the launcher fills them from the scenario, as the sonar's)
    sphere_centers: []  # m, ξ, η, ζ of each sphere, concatenated
    sphere_radii: []  # r, m, radius of each sphere
    cylinder_centers: []  # m, ξ, η of each vertical cylinder's axis, concatenated
    cylinder_radii: []  # m, radius of each cylinder
    cylinder_tops: []  # m, depth of each cylinder's top
    cylinder_bottoms: []  # m, depth of each cylinder's bottom
    box_lower_corners: []  # m, ξ, η, ζ of each box's lower corner, concatenated
    box_upper_corners: []  # m, ξ, η, ζ of each box's upper corner, concatenated
    sphere_velocities: []  # m/s, velocity (ξ, η, ζ) of each sphere, concatenated; empty: all still (the centres are the positions at t = 0)
    cylinder_velocities: []  # m/s, velocity (ξ, η, ζ) of each cylinder, concatenated; empty: all still
    box_velocities: []  # m/s, velocity (ξ, η, ζ) of each box, concatenated; empty: all still
    obstacle_numbers: []  # the number (1-based: the scenario file's order) of each sphere, then each cylinder, then each box; empty: numbered in that order
    # the capsule that stands for the hull in the contact check (Prestero 2001)
    hull:
      length: 1.33  # L, m, overall hull length (the capsule's, ends included)
      diameter: 0.191  # d, m, maximum hull diameter (the capsule's)
      nose_ahead_of_origin: 0.611  # m, distance from the centre of buoyancy (the body origin) forward to the nose

sonar:
  ros__parameters:
    use_sim_time: false  # the node answers the stamps of what it receives; ROS time plays no part (docs/design.md §10)
    beams: 61  # s, number of beams
    field_of_view: 3.141592653589793  # rad, angle between the outermost beams
    range_min: 0.1  # m, closest measurable range; closer hits read −inf
    range_max: 100.0  # m, maximum range; no return reads +inf
    scan_period: 0.5  # s, time between scans
    range_noise: 0.0  # σ, m, standard deviation of Gaussian range noise (0: off)
    dropout_probability: 0.0  # probability that a returning beam reads no return
    seed: 0  # seed of the noise and dropout generator
    mount: body  # 'body': the fan is fixed to the hull and pitches with it (a forward-looking sonar in the nose); 'level': it stays in the horizontal plane at the vehicle's depth (config/sets/paper_rule.yaml)
    sphere_centers: []  # m, ξ, η, ζ of each sphere, concatenated
    sphere_radii: []  # r, m, radius of each sphere
    cylinder_centers: []  # m, ξ, η of each vertical cylinder's axis, concatenated
    cylinder_radii: []  # m, radius of each cylinder
    cylinder_tops: []  # m, depth of each cylinder's top
    cylinder_bottoms: []  # m, depth of each cylinder's bottom
    box_lower_corners: []  # m, ξ, η, ζ of each box's lower corner, concatenated
    box_upper_corners: []  # m, ξ, η, ζ of each box's upper corner, concatenated
    sphere_velocities: []  # m/s, velocity (ξ, η, ζ) of each sphere, concatenated; empty: all still (the centres are the positions at t = 0)
    cylinder_velocities: []  # m/s, velocity (ξ, η, ζ) of each cylinder, concatenated; empty: all still
    box_velocities: []  # m/s, velocity (ξ, η, ζ) of each box, concatenated; empty: all still
    obstacle_numbers: []  # the number (1-based: the scenario file's order) of each sphere, then each cylinder, then each box; empty: numbered in that order

guidance:
  ros__parameters:
    use_sim_time: false  # the node answers the stamps of what it receives; ROS time plays no part (docs/design.md §10)
    method: mpc  # kinematic law: 'los' (LOS + backstepping) or 'mpc'
    period: 0.1  # T, s, guidance period, also the MPC sample time
    surge_speed: 1.0  # u_d, m/s, desired surge speed
    acceptance_radius: 10.0  # R_k, m, radius of the sphere of acceptance
    waypoints: []  # p_k, m, ξ, η, ζ of each waypoint, concatenated (world_ned)
    use_sonar: true  # wait for and use /auv/sonar scans (false: no obstacle avoidance)
    scan_timeout: 5.0  # s (wall), longest wait for a due scan before stepping without it
    los:
      pitch_lookahead: 10.0  # Δθ, m, vertical look-ahead distance
      yaw_lookahead: 10.0  # Δψ, m, lateral look-ahead distance
      pitch_gain: 0.2  # k_q, 1/s, pitch backstepping gain
      yaw_gain: 0.2  # k_r, 1/s, yaw backstepping gain
      integral: false  # integral LOS (Børhaug et al. 2008) in both planes, to cancel a current's or a trim's steady drift (false: the paper's (11))
      sideslip_compensation: false  # aim the velocity over ground, not the nose: subtract the measured crab angle atan(v/u) from ψ_ed and add the angle of attack atan(w/u) to θ_ed, each within ±0.5 rad and none below u = 0.3 m/s (false: the paper's (11))
      cross_integral_gain: 0.5  # κ_y, m/s, integral LOS gain of the lateral plane (Børhaug et al. 2008 need it below u_d less the current's speed)
      vertical_integral_gain: 0.5  # κ_z, m/s, integral LOS gain of the vertical plane
      integral_rate_band: 0.1  # m/s, the integral LOS integrates a plane's error only while the error changes slower than this: a steady offset, not the transient of a leg switch (0: always)
    mpc:
      pitch_lag: 1.0  # T1, s, time constant of the modelled pitch-rate loop (15)
      yaw_lag: 1.0  # T2, s, time constant of the modelled yaw-rate loop (15)
      prediction_horizon: 8  # Np, steps, prediction horizon
      control_horizon: 3  # Nc, steps, control horizon (moves after it are zero)
      state_weights: [2.0, 2.0, 2.0, 2.0, 1.0, 1.0]  # Q, diagonal of Q for [ȳ_e, z̄_e, θ_e, ψ_e, q, r]
      input_weights: [2.0, 2.0]  # R, diagonal of R for [q_d, r_d]
      max_pitch_rate: 0.15  # u_max,1, rad/s, bound on q_d
      max_yaw_rate: 0.2  # u_max,2, rad/s, bound on r_d
      stability_constraint: true  # impose the stability constraint (28)
      stability_penalty: 10.0  # ρ, L1 exact-penalty weight of the stability constraint
      offset_free: false  # offset-free model: plan on the angle errors from the equilibrium that cancels the measured drift of (10), b_y = v cos ψ_e + w sin ψ_e sin θ_e and b_z = w cos θ_e (false: the paper's model, which has no drift)
    avoidance:
      safe_distance: 2.0  # y_es, m, safe distance kept between the vehicle and an obstacle
      run_split_distance: 3.0  # m, adjacent hits farther apart than this plus ρ·Δψ_b belong to different obstacles
      association_gate: 8.0  # m, a run of hits this close to an obstacle's remembered points is that obstacle
      passing_margin: 1.0  # m, an obstacle is passed (and released) once all of it lies this far behind the vehicle along the leg (the stern is 0.72 m aft of the origin)
      memory_radius: 150.0  # m, an obstacle all of whose points are farther than this from the vehicle is forgotten
      resolution_margin: false  # add half the beam spacing at the hit range, ρ·Δψ_b/2, to the offsets
      moving_speed: 0.1  # m/s, an obstacle whose speed fitted from the scans is at least this is a moving contact, judged where it will be when the vehicle is abreast of it
      motion_window: 4.0  # s, the scans of the last this many seconds give a contact's velocity
      motion_horizon: 60.0  # s, a moving contact is predicted at most this far ahead
      rule: predictive  # how the penalty is chosen: 'predictive' (from the vehicle's predicted track, docs/avoidance.md) or 'paper' (the paper's Steps 3-5, held until the obstacle is passed; config/sets/paper_rule.yaml)
      clearance_margin: 0.4  # m, predictive rule: predicted clearance asked beyond the safe distance (the prediction's error, the hull's half-width)
      track_horizon: 50.0  # s, predictive rule: how far ahead the track is predicted
      track_step: 0.25  # s, predictive rule: time step of the prediction
      slow_factor: 0.6  # predictive rule: the speed tried, as a fraction of u_d, when no penalty keeps the clearance at full speed
      infeasible_clearance: 0.2  # m, predictive rule: a predicted clearance below this with every candidate is an infeasible avoidance, reported
      mpc_response: [-0.0167, -0.1205, 0.43]  # predictive rule: the MPC's closed loop as r_d = k_y ȳ_e + k_ψ ψ_e + k_r r at 1 m/s (k_y scales with u_d), fitted to runs of the MPC as tuned (docs/avoidance.md): [k_y (rad/s/m), k_ψ (1/s), k_r]

controller:
  ros__parameters:
    use_sim_time: false  # the node answers the stamps of what it receives; ROS time plays no part (docs/design.md §10)
    method: smc  # dynamics controller: 'smc' (sliding mode, docs/design.md §6) or 'pid' (baseline, §7)
    period: 0.02  # s, controller period: one command per odometry (the simulator's step_period)
    reference_lag: true  # SMC only: q_d, r_d through the MPC's lag (15) first (docs/design.md §6 mpc_reference_lag); false for LOS+SMC
    guidance_period: 0.1  # T, s, guidance period: odometry stamped on a multiple of it waits for the setpoint of that stamp
    setpoint_timeout: 2.0  # s (wall), longest wait for a due setpoint before the safe command
    diagnostics_period: 1.0  # s, simulation time between /diagnostics messages
    # docs/design.md §8 (the paper's Table 2); (35) with anti-windup (§6), as written with conditional_integration: false
    smc:
      lambda1_decay: [1.0, 1.0, 1.0]  # c1, 1/s, decay rate of λ1 in the auxiliary system (34)
      lambda2_decay: [1.0, 1.0, 1.0]  # c2, 1/s, decay rate of λ2 in the auxiliary system (34)
      z2_gain: [0.1, 0.1, 0.1]  # c3, 1/s, sliding variable z2 = c3 z1 + z1' (35)
      z3_gain: [0.5, 0.5, 0.5]  # c4, 1/s, sliding variable z3 = c4 z1 + z2 (35)
      reaching_gain: [1.0, 1.0, 1.0]  # c5, 1/s, feedback of z3 in the control law (36)
      attenuation: 0.2  # γ, disturbance attenuation level; (36) adds (1/(2γ²) + ½) z3
      conditional_integration: true  # anti-windup: hold a channel's ∫(v_d − v_a) while its actuator saturates that way (false: (35) as written)
    # docs/design.md §8 (the paper's Table 2). The paper does not state the unit of n_p for these gains: with n_p in
    # rad/s and the trim n_0 ≈ 101.6 rad/s (docs/design.md §7) they work as given; the speed loop is soft but harmless.
    pid:
      propeller_proportional: 20.0  # k_pp, rad/s per m/s, surge speed error gain
      propeller_integral: 3.0  # k_ip, rad/s per m, integral of the surge speed error
      propeller_derivative: 8.0  # k_dp, rad/s per m/s², surge acceleration gain
      stern_plane_proportional: 2.0  # k_ps, rad/rad, pitch error gain
      stern_plane_integral: 0.1  # k_is, 1/s, integral of the pitch error
      stern_plane_derivative: 2.0  # k_ds, s, pitch error rate gain
      rudder_proportional: 2.0  # k_pr, rad/rad, heading error gain
      rudder_integral: 0.1  # k_ir, 1/s, integral of the heading error
      rudder_derivative: 2.0  # k_dr, s, heading error rate gain
    # the reference lag's T1, T2: keep them equal to the guidance's mpc.pitch_lag and mpc.yaw_lag
    lag:
      pitch_time_constant: 1.0  # T1, s, pitch-rate inner-loop time constant of the MPC model (15)
      yaw_time_constant: 1.0  # T2, s, yaw-rate inner-loop time constant of the MPC model (15)

# the live Foxglove view (auv-launch --view, docs/design.md §16); started only on request, no part of the loop
viewer:
  ros__parameters:
    use_sim_time: false  # it logs by the stamps it receives; ROS time plays no part
    host: 127.0.0.1  # address the Foxglove WebSocket server listens on (0.0.0.0: every interface)
    port: 8765  # TCP port of the Foxglove WebSocket server (Foxglove's default; auv-launch --view PORT sets it)
    publish_rate: 30.0  # Hz, most messages a channel sends per wall-clock second; the rest are dropped (the view never slows the loop)
    trail_spacing: 0.5  # m, distance between the points of the vehicle's trail
    trail_length: 20000  # points of the trail kept (the oldest go first)
