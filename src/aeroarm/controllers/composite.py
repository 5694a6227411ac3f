"""The paper's decoupled architecture: a UAV controller and an arm controller, chosen apart.

A UAV controller has ``reset()``, ``update(t, meas, ref) -> (f_B, M_B)`` and ``log_values()``;
an arm controller has ``reset()``, ``update(t, meas, ref) -> tau`` and ``log_values()``. Each
treats the other subsystem and the environment as disturbances.
"""

from __future__ import annotations

import numpy as np

from ..references.base import Reference
from .base import Command, Measurement


class DecoupledController:
    """Both loops side by side; the log prefixes are ``uav_`` and ``arm_``."""

    def __init__(self, uav, arm=None):
        self.uav = uav
        self.arm = arm
        self.name = f"{getattr(uav, 'name', 'uav')}+{getattr(arm, 'name', 'none')}"
        self._tau0 = np.zeros(0)
        self._keys: dict = {}  # (prefix, the part's keys) -> the prefixed keys (the log asks every step)

    def reset(self) -> None:
        self.uav.reset()
        if self.arm is not None:
            self.arm.reset()

    def update(self, t: float, meas: Measurement, ref: Reference) -> Command:
        f_B, M_B = self.uav.update(t, meas, ref)
        tau = self.arm.update(t, meas, ref) if self.arm is not None else self._tau0
        return Command(np.asarray(f_B, dtype=float), np.asarray(M_B, dtype=float), np.asarray(tau, dtype=float))

    def _prefixed(self, prefix: str, values: dict) -> zip:
        names = tuple(values)
        keys = self._keys.get((prefix, names))
        if keys is None:
            keys = self._keys[(prefix, names)] = [f"{prefix}{k}" for k in names]
        return zip(keys, values.values())

    def log_parts(self) -> list[np.ndarray] | None:
        """The values of :meth:`log_values` as one array per loop, in their order (what the log
        stores at every sample after the first), or None if a loop has no ``log_vector``."""
        parts = [self.uav, self.arm] if self.arm is not None else [self.uav]
        if not all(hasattr(p, "log_vector") for p in parts):
            return None
        return [p.log_vector() for p in parts]

    def log_values(self) -> dict[str, np.ndarray]:
        out = dict(self._prefixed("uav_", self.uav.log_values()))
        if self.arm is not None:
            out.update(self._prefixed("arm_", self.arm.log_values()))
        return out
