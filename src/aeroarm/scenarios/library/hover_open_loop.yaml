name: hover_open_loop
description: "Default fully actuated platform hovering under an open-loop wrench (coupled plant)"
seed: 0
platform: hexa
sim:
  plant: coupled
  actuator_model: rotors
  dt: 0.001          # s
  duration: 10.0     # s
  ctrl_rate: 1000    # Hz
  log_rate: 100      # Hz
initial:
  position: [0.0, 0.0, 0.0]
  q: [0.0, -90.0, 0.0]   # deg: the arm hanging straight down. Open loop, the platform is in an
                         # unstable equilibrium; with the arm at q_home round-off grows enough to
                         # tip it after about 15 s, hanging it holds for minutes.
reference: {type: hold}
controller:
  uav: open_loop
  arm: open_loop
  open_loop:
    wrench: hover    # total weight through the system CoM
    tau: gravity     # G(q_home)
disturbances: []
