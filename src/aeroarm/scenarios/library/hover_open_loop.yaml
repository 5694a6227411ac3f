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
reference: {type: hold}
controller:
  uav: open_loop
  arm: open_loop
  open_loop:
    wrench: hover    # total weight through the system CoM
    tau: gravity     # G(q_home)
disturbances: []
