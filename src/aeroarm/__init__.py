"""aeroarm: model, simulate and control aerial manipulators (a multirotor UAV carrying an arm).

Conventions (spec Part 1 A): inertial frame z-up, gravity ``-g e3``; body frame FLU at the UAV
centre of mass; ``R_WB`` maps body to inertial coordinates; angular velocity ``w_B`` in the body
frame; quaternions are stored ``(x, y, z, w)`` as in Pinocchio and SciPy.
"""

__version__ = "0.1.0"
