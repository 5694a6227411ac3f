# The paper's controllers under model mismatch and disturbances, on the ground-truth (coupled) plant:
# which one keeps the end effector within 2 cm in 95 % of the runs, with the interval.
#   aeroarm sweep paper_robustness --out runs/robustness
name: paper_robustness
description: "Paper 4.1 helix (both UAVs) and 4.2 hover sampling, NDOBC and ASMC, coupled plant: mass and inertia mismatch +-30 %, Table D disturbance amplitudes x [0.5, 2] with random phases"
samples: 1000                  # per case: 6 cases, 6000 runs of 30 s
seed: 2023
method: latin_hypercube
set:
  sim.plant: coupled           # the floating-base multibody ground truth
  sim.log_rate: 100            # Hz: the metrics from 100 Hz samples (the plant steps at 1 kHz)
  disturbances.0.phase: [0.0, 0.0, 0.0]   # rad, each entry drawn below (the sinusoids are 0, 1, 2 in every case)
  disturbances.1.phase: [0.0, 0.0, 0.0]
  disturbances.2.phase: [0.0, 0.0, 0.0]
cases:
  - {name: helix_under_ndobc, base: helix_under_ndobc}    # octorotor (under-actuated)
  - {name: helix_under_asmc, base: helix_under_asmc}
  - {name: helix_full_ndobc, base: helix_full_ndobc}      # tilted hexarotor (fully actuated)
  - {name: helix_full_asmc, base: helix_full_asmc}
  - name: hover_sampling_ndobc
    base: hover_sampling_ndobc
    set:                       # the library's list with its three sinusoids first, so that 0, 1, 2 are them here too
      disturbances:
        - {type: sinusoid, target: uav_force}
        - {type: sinusoid, target: uav_moment}
        - {type: sinusoid, target: joint}
        - {type: gust, peak_force: 10.0, direction: [2.0, 1.0, 0.0], t_start: 8.0, duration: 3.0}
        - {type: branch, model: paper, mode: grasp, contact_time: 12.0, cut_time: 20.0,
           cantilever: {diameter: 0.010}, base_offset: [0.0, 0.5, 0.0], rest_direction: [0.0, -1.0, 0.0]}
        - {type: cutting_load, force: [6.0, 0.0, 0.0], t_start: 16.0, t_stop: 20.0, onset: 0.5}
  - name: hover_sampling_asmc
    base: hover_sampling_asmc
    set:
      disturbances:
        - {type: sinusoid, target: uav_force}
        - {type: sinusoid, target: uav_moment}
        - {type: sinusoid, target: joint}
        - {type: gust, peak_force: 10.0, direction: [2.0, 1.0, 0.0], t_start: 8.0, duration: 3.0}
        - {type: branch, model: paper, mode: grasp, contact_time: 12.0, cut_time: 20.0,
           cantilever: {diameter: 0.010}, base_offset: [0.0, 0.5, 0.0], rest_direction: [0.0, -1.0, 0.0]}
        - {type: cutting_load, force: [6.0, 0.0, 0.0], t_start: 16.0, t_stop: 20.0, onset: 0.5}
vary:
  uncertainty.uav_mass: {uniform: [0.7, 1.3]}     # plant = nominal x factor; the controllers keep the nominal
  uncertainty.uav_inertia: {uniform: [0.7, 1.3]}
  uncertainty.arm_mass: {uniform: [0.7, 1.3]}
  uncertainty.tool_mass: {uniform: [0.7, 1.3]}
  disturbances[0].scale: {uniform: [0.5, 2.0]}    # x the Table D amplitudes
  disturbances[1].scale: {uniform: [0.5, 2.0]}
  disturbances[2].scale: {uniform: [0.5, 2.0]}
  disturbances[0].phase[0]: {uniform: [0.0, 6.283185307179586]}
  disturbances[0].phase[1]: {uniform: [0.0, 6.283185307179586]}
  disturbances[0].phase[2]: {uniform: [0.0, 6.283185307179586]}
  disturbances[1].phase[0]: {uniform: [0.0, 6.283185307179586]}
  disturbances[1].phase[1]: {uniform: [0.0, 6.283185307179586]}
  disturbances[1].phase[2]: {uniform: [0.0, 6.283185307179586]}
  disturbances[2].phase[0]: {uniform: [0.0, 6.283185307179586]}
  disturbances[2].phase[1]: {uniform: [0.0, 6.283185307179586]}
  disturbances[2].phase[2]: {uniform: [0.0, 6.283185307179586]}
criterion: {metric: ee_error_max_m, at_most: 0.02, fraction: 0.95}
