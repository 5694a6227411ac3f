name: hover_sampling_asmc
description: "Paper 4.2: fly 2 m, hold the end-effector at a branch, gust, grasp, cut; fully actuated, ASMC + asmc"
seed: 0
platform: hexa
sim:
  plant: decoupled
  actuator_model: rotors
  dt: 0.001                 # s
  duration: 30.0            # s
  ctrl_rate: 1000           # Hz
  log_rate: 1000            # Hz
  reaction: true            # decoupled plant: the branch force also reaches the UAV (spec Part 1 F)
initial:
  position: [0.0, 0.0, 0.0]
reference:
  type: quintic             # rest-to-rest [0, 0, 0] -> [2, 0, 0] m over [0, 6] s, then hold
  end: [2.0, 0.0, 0.0]
  duration: 6.0
  psi_deg: 0.0
controller:
  uav: asmc
  arm: asmc
disturbances:
  - {type: gust, peak_force: 10.0, direction: [2.0, 1.0, 0.0], t_start: 8.0, duration: 3.0}   # 1-cos gust, N
  - {type: sinusoid, target: uav_force, scale: 0.5}     # turbulence: Table D dist.* at scale 0.5
  - {type: sinusoid, target: uav_moment, scale: 0.5}
  - {type: sinusoid, target: joint, scale: 0.5}
  - type: branch            # Table D hover.branch: d = 10 mm, L = 0.5 m -> K_b = 24 N m/rad
    model: paper
    mode: grasp
    contact_time: 12.0      # s
    cut_time: 20.0          # s: F_ee = 0 after the cut
    cantilever: {diameter: 0.010}
    base_offset: [0.0, 0.5, 0.0]      # hinge = p_ee(t_c) + offset, m
    rest_direction: [0.0, -1.0, 0.0]  # at rest at contact
  - {type: cutting_load, force: [6.0, 0.0, 0.0], t_start: 16.0, t_stop: 20.0, onset: 0.5}   # N at the EE
uncertainty:
  uav_mass: 1.2
  uav_inertia: 1.2
  arm_mass: 1.2
  tool_mass: 1.5
