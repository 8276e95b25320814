# The REMUS 100 coefficients, in one file: the plant of the simulator and the nominal model of the controllers.
# A ROS 2 params file whose one section, /**, applies to every node that loads it; the two nodes that declare
# vehicle.* load it as a second params file, beside config/params.yaml:
#   ros2 run auv_sim simulator --ros-args --params-file config/params.yaml --params-file config/vehicle/remus100.yaml
#   ros2 run auv_control controller --ros-args --params-file config/params.yaml --params-file config/vehicle/remus100.yaml
# auv-launch reads it too (--vehicle, this file by default) and gives both nodes its values; a node section of
# config/params.yaml or a --set (controller.vehicle.mass=...) may still change one node's copy, on purpose.
# Sources: Prestero (2001), the coefficient tables of ch. 4 and his simulator's damping set (docs/design.md §2, §9);
# Yao et al. (2020) for the ±25° fin limit. Every value mirrors the default of auv_model.remus100.Remus100 (a test
# checks that); the model uncertainty of a scenario scales the plant's hydrodynamic ones, never this file.

/**:
  ros__parameters:
    vehicle:
      mass: 30.48  # m, kg, vehicle mass
      weight: 299.0  # W, N, weight, equal to buoyancy B
      cg_below_cb: 0.0196  # z_g, m, centre of gravity below centre of buoyancy
      inertia_pitch: 3.45  # I_y, kg m^2, pitch moment of inertia
      inertia_yaw: 3.45  # I_z, kg m^2, yaw moment of inertia
      added_mass_surge: -0.93  # X_u̇, kg, surge added mass
      added_mass_sway: -35.5  # Y_v̇, kg, sway added mass
      added_mass_heave: -35.5  # Z_ẇ, kg, heave added mass
      added_mass_sway_yaw: 1.93  # Y_ṙ, kg m, sway force from yaw acceleration
      added_mass_yaw_sway: 1.93  # N_v̇, kg m, yaw moment from sway acceleration
      added_mass_heave_pitch: -1.93  # Z_q̇, kg m, heave force from pitch acceleration
      added_mass_pitch_heave: -1.93  # M_ẇ, kg m, pitch moment from heave acceleration
      added_inertia_pitch: -4.88  # M_q̇, kg m^2, pitch added inertia
      added_inertia_yaw: -4.88  # N_ṙ, kg m^2, yaw added inertia
      surge_drag: -1.62  # X_u|u|, kg/m, axial drag
      surge_from_pitch_rate: -1.93  # X_qq, kg m, surge force from q²
      surge_from_yaw_rate: -1.93  # X_rr, kg m, surge force from r²
      sway_crossflow: -1310.0  # Y_v|v|, kg/m, sway cross-flow drag
      heave_crossflow: -131.0  # Z_w|w|, kg/m, heave cross-flow drag
      pitch_crossflow: -188.0  # M_q|q|, kg m^2, pitch rotational drag
      yaw_crossflow: -94.0  # N_r|r|, kg m^2, yaw rotational drag
      sway_from_yaw_rate: 0.632  # Y_r|r|, kg, sway force from r|r|
      heave_from_pitch_rate: -0.632  # Z_q|q|, kg, heave force from q|q|
      pitch_from_heave: 3.18  # M_w|w|, kg, pitch moment from w|w|
      yaw_from_sway: -3.18  # N_v|v|, kg, yaw moment from v|v|
      sway_lift: -28.6  # Y_uv, kg/m, body and fin lift in sway
      heave_lift: -28.6  # Z_uw, kg/m, body and fin lift in heave
      sway_from_surge_yaw: 5.22  # Y_ur, kg, combined u·r sway coefficient
      heave_from_surge_pitch: -5.22  # Z_uq, kg, combined u·q heave coefficient
      pitch_from_surge_heave: 24.0  # M_uw, kg, combined u·w pitch coefficient
      yaw_from_surge_sway: -24.0  # N_uv, kg, combined u·v yaw coefficient
      pitch_damping: -2.0  # M_uq, kg m, pitch damping from u·q
      yaw_damping: -2.0  # N_ur, kg m, yaw damping from u·r
      rudder_sway: 9.64  # Y_uuδr, kg/(m rad), sway force per u²δ_r
      rudder_yaw: -6.15  # N_uuδr, kg/rad, yaw moment per u²δ_r
      sternplane_heave: -9.64  # Z_uuδs, kg/(m rad), heave force per u²δ_s
      sternplane_pitch: -6.15  # M_uuδs, kg/rad, pitch moment per u²δ_s
      propeller_thrust: 0.00015698  # k_p, N s², thrust per n_p|n_p| (n_p in rad/s)
      max_propeller_speed: 157.08  # n_max, rad/s, propeller speed limit (1500 rpm)
      fin_limit: 0.4363323129985824  # δ_max, rad, stern-plane and rudder limit (paper ±25°; Prestero's hardware ±13.6° = 0.2374)
