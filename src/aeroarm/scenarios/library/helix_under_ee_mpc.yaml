name: helix_under_ee_mpc
description: "Beyond the paper (issue 13): helix_under_ee_first with the model-predictive end-effector arm (ee_mpc, OSQP at every step; the Python engine)"
seed: 0
platform: octo
sim:
  plant: decoupled          # the paper's plant; --set sim.plant=coupled for the ground truth
  actuator_model: rotors
  dt: 0.001                 # s
  duration: 30.0            # s, three turns
  ctrl_rate: 1000           # Hz
  log_rate: 1000            # Hz, every control sample (Section E statistics)
  reaction: false
  engine: python            # the compiled engine does not have ee_mpc (it refuses it)
initial:                    # helix.start: matched
  position: [0.0, 0.0, 0.0]
  velocity: [0.4, 0.9424777960769379, 0.0]   # v_d(0) = [v, r w, 0], m/s
reference:
  type: helix               # x = v t, y = r sin(w t), z = r (1 - cos(w t))
  speed: 0.4                # m/s
  radius: 1.5               # m
  period: 10.0              # s
  psi_deg: 0.0
  arm_amplitude: [10.0, 10.0, 10.0]   # deg, q_d = q_home + A sin(2 pi t / T_q)
  arm_period: [12.0, 10.0, 8.0]       # s
controller:
  uav: ndobc
  arm: ee_mpc              # a QP on the EE error over a short horizon, torque and joint limits as constraints (docs/controllers.md)
  uav_gains:
    # Spec D.2's analytic omega_d uses Delta_p_hat and drops its rate; under the Table D sinusoids
    # its error exceeds omega_d on the octorotor (tests/test_ndobc.py). The filtered numeric
    # derivative with a 10 ms filter is better on both plants (mean position error 0.31 vs 0.95 cm);
    # the spec's 2-5 dt filter (3 ms) saturates the octorotor on the coupled plant
    # (tests/test_controllers_all.py).
    omega_d: numeric
    numeric_tau: 0.01       # s
disturbances:               # Table D dist.*, scale 1
  - {type: sinusoid, target: uav_force}    # [8, 10, 8] N at [0.20, 0.25, 0.30] Hz, inertial
  - {type: sinusoid, target: uav_moment}   # [0.5, 0.5, 0.15] N m at [0.5, 0.4, 0.3] Hz, body
  - {type: sinusoid, target: joint}        # [0.20, 0.40, 0.15] N m at [0.5, 0.8, 1.0] Hz
uncertainty:                # Table D uncertain: plant = nominal x factor, controllers nominal
  uav_mass: 1.2
  uav_inertia: 1.2
  arm_mass: 1.2
  tool_mass: 1.5
