# A named parameter set (auv-launch --set-file config/sets/mpc_damped.yaml): the MPC tuned so that it captures a
# new leg without overshoot (docs/design.md §11, "Leg capture"). The paper's Table 2 (config/params.yaml) stays
# the default; make run records this set beside it as paper-mpc_smc_damped.
# With Table 2 (Np = 8 at T = 0.1 s, equal weights on ȳ_e and ψ_e) the MPC acts about like
# r_d = −(0.047 y_e + 0.248 ψ_e + 0.286 r): a 5.3 m look-ahead, damping ζ ≈ 0.45, ~20 % overshoot after each switch.
# A 2 s horizon with three times the weight on the angle errors and a five times heavier move penalty damps it.
guidance.mpc.prediction_horizon: 20          # Np, steps (paper: 8)
guidance.mpc.state_weights: [2.0, 2.0, 6.0, 6.0, 1.0, 1.0]  # Q for [ȳ_e, z̄_e, θ_e, ψ_e, q, r] (paper: [2, 2, 2, 2, 1, 1])
guidance.mpc.input_weights: [10.0, 10.0]     # R for [q_d, r_d] (paper: [2, 2])
