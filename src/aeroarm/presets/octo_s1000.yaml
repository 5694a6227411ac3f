# Default under-actuated platform (spec Part 2 Table D, C.1): DJI S1000-class octorotor, X layout.
name: octo_s1000
g: 9.81                      # m/s^2
uav:
  mass: 7.5                  # kg, UAV alone (frame, battery, avionics, mount, base servo)
  inertia: [0.36, 0.36, 0.62]   # kg m^2, principal, about the UAV CoM (FLU)
  rotors:
    ring:
      count: 8
      radius: 0.5225         # m, half the 1045 mm diagonal wheelbase
      first_azimuth_deg: 22.5
      cant_deg: 0.0          # parallel rotors
      first_spin: cw         # sigma_i = (-1)^(i+1)
      c_tau: 0.02            # m, drag/thrust ratio
      thrust_min: 0.0        # N
      thrust_max: 25.0       # N
arm:
  # Spec Part 2 Table D: anthropomorphic yaw-pitch-pitch arm with a shear cutter.
  mount: {position: [0.10, 0.0, -0.20], rpy_deg: [0.0, 0.0, 0.0]}   # B_T_0, below hub and battery [m]
  angles_in: deg
  dh:            # [a (m), alpha (deg), d (m), theta offset (deg)], standard DH (P6)
    - [0.00, 90.0, 0.0, 0.0]
    - [0.30, 0.0, 0.0, 0.0]
    - [0.30, 0.0, 0.0, 0.0]   # frame 3 origin = cutter tip
  links:         # mass [kg], CoM [m] and inertia about CoM [kg m^2] in DH frame i
    - {mass: 0.03, com: [0.0, 0.0, 0.0], inertia: 1.0e-6}                      # bracket
    - {mass: 0.08, com: [-0.15, 0.0, 0.0], inertia: [1.0e-6, 6.0e-4, 6.0e-4]}  # 0.30 m carbon tube
    - {mass: 0.06, com: [-0.15, 0.0, 0.0], inertia: [1.0e-6, 4.5e-4, 4.5e-4]}  # 0.30 m carbon tube
  motors:        # servo bodies; link 0 = on the UAV (its mass is inside uav.mass)
    - {link: 0, mass: 0.082, position: [0.0, 0.0, 0.0], inertia: 2.3e-5}  # XM430-class, joint 1
    - {link: 1, mass: 0.165, position: [0.0, 0.0, 0.0], inertia: 7.4e-5}  # XM540-class at frame-1 origin
    - {link: 2, mass: 0.082, position: [0.0, 0.0, 0.0], inertia: 2.3e-5}  # XM430-class at frame-2 origin
  tool:
    offset: {position: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0]}       # EE = frame 3 origin
    body: {mass: 0.15, com: [-0.02, 0.0, 0.0], inertia: 1.0e-4}          # servo shear
  q_home: [0.0, -45.0, 90.0]                # deg; tip at [0.524, 0, -0.20] m in B
  joint_limits: [[-180.0, 180.0], [-135.0, 90.0], [-150.0, 150.0]]   # deg
  tau_max: [3.0, 7.5, 3.0]                  # N m, about 70 % of stall
  qd_max: [240.0, 240.0, 240.0]             # deg/s
