name: hover_sampling_under_ee_first
description: "Beyond the paper (issue 13): hover sampling on the under-actuated octorotor, NDOBC + the end-effector-first arm (ee_first)"
seed: 0
platform: octo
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
  uav: ndobc
  arm: ee_first            # task-space inverse dynamics of the EE point on the moving base (docs/controllers.md)
  uav_gains:                # the octorotor's NDOBC as in helix_under_ndobc
    omega_d: numeric
    numeric_tau: 0.01       # s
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
