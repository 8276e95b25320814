# The default campaign (make campaign): the new user's square (config/scenarios/square20.yaml, three 60 m legs
# at 20 m depth) with its obstacles drawn anew in every sample, a third of them crossing their leg, the start
# and heading perturbed, the speed, the model (the paper's ±20 %), the sonar and the current drawn.
name: default
base: ../scenarios/square20.yaml
methods: [los_pid, los_smc, mpc_smc]
samples: 50
seed: 1
time_limit: 300           # wall seconds per mission (a mission takes 2-6 s here)
draw:
  obstacles: {count: [1, 3], radius: [2, 5], along: [0.3, 0.8], beside: [-3, 3]}
  moving: {probability: 0.3, speed: [0.1, 0.5]}
  start: {offset: [0, 2], heading: [-0.3, 0.3]}
  surge_speed: [0.8, 1.2]
  uncertainty_scale: [0.8, 1.2]
  sonar: {range_noise: [0, 0.05], dropout_probability: [0, 0.2]}
  current: {speed: [0, 0.2]}
