"""Compiled rigid-body dynamics on flat arrays read from a Pinocchio model (Pinocchio stays the model
builder and the reference): :mod:`~aeroarm.dynamics.flat` reads the model, :mod:`~aeroarm.dynamics.algorithms`
holds RNEA, CRBA, ABA, the Coriolis matrix and frame kinematics."""

from .flat import FlatModel, flatten

__all__ = ["FlatModel", "flatten"]
