# The hard campaign (issue 28, make campaign-hard): a path drawn anew in every sample -- 3-5 legs of 40-90 m, turns
# of 45-135° either way, legs climbing or diving at up to 15° within 10-40 m of depth -- and 3-8 obstacles, two to
# four on each leg that has any, anywhere along it from just after its turn, on it or up to 6 m beside it (in the
# corridor back from the one before): spheres, vertical cylinders and boxes of 1.5-10 m; a quarter of them moving,
# across the leg or down it head-on drifting across, at 0.1-0.5 m/s; currents of up to 0.5 m/s, surge speeds of
# 0.6-1.5 m/s (a current at most 0.4 of the sample's speed: one the vehicle stems with authority left to turn), sonar
# noise of up to 5 cm and dropouts of up to 20 %, the model's ±20 %.
name: hard
base: ../scenarios/square20.yaml
methods: [los_pid, los_smc, mpc_smc]
samples: 200
seed: 28
time_limit: 600           # wall seconds per mission
draw:
  path: {legs: [3, 5], length: [40, 90], turn: [45, 135], slope: [0, 15], depth: [10, 40]}
  obstacles: {count: [3, 8], per_leg: [2, 4], radius: [1.5, 10], along: [0.05, 0.95], beside: [-6, 6],
              shapes: {sphere: 0.4, cylinder: 0.3, box: 0.3}}
  moving: {probability: 0.25, speed: [0.1, 0.5], head_on: 0.4}
  start: {offset: [0, 2], heading: [-0.3, 0.3]}
  surge_speed: [0.6, 1.5]
  uncertainty_scale: [0.8, 1.2]
  sonar: {range_noise: [0, 0.05], dropout_probability: [0, 0.2]}
  current: {speed: [0, 0.5], of_surge: 0.4}
