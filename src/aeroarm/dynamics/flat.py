"""A Pinocchio model as flat arrays, for the compiled dynamics (:mod:`aeroarm.dynamics.algorithms`).

Pinocchio builds the model (from the platform description or a URDF) and stays the reference; this
module reads out what the recursive algorithms need, once per model: for every joint (Pinocchio's
joints 1 .. njoints-1, in its order, so that parents come before their children) its parent, type,
index in ``q`` and ``v``, axis, placement in the parent joint's frame and the spatial inertia of the
body it carries; for every frame, its joint and placement. Nothing in these arrays changes during a
run (the per-step data, such as the gravity that each subtree feels, are arguments of the
algorithms).

The columns of the tables are declared once, as :class:`~aeroarm.layout.Layout` s (:data:`JOINT_INT`,
:data:`JOINT_FLOAT`, :data:`FRAME_FLOAT`); the algorithms read them through the offsets derived there,
never through literal numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from ..layout import Layout


#: Joint types of the flat model.
FREE_FLYER, REVOLUTE, PRISMATIC = 0, 1, 2

#: Integer columns of a joint: parent (-1: the world), type, first index in q, first index in v, nv.
JOINT_INT = Layout(name="joint_int", parent=(), type=(), iq=(), iv=(), nv=())
#: Float columns of a joint: unit axis (joint frame; revolute and prismatic), placement in the
#: parent joint's frame (rotation row-major, translation), spatial inertia of its body (6 x 6,
#: row-major, Pinocchio's order: linear then angular, about the joint origin).
JOINT_FLOAT = Layout(name="joint_float", axis=3, R=9, p=3, inertia=36)
#: Float columns of a frame: placement in its joint's frame (rotation row-major, translation).
FRAME_FLOAT = Layout(name="frame_float", R=9, p=3)

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_kind(jm) -> tuple[int, np.ndarray]:
    """The flat type and unit axis of a Pinocchio joint model; a joint it cannot take is refused."""
    name = jm.shortname()
    if name == "JointModelFreeFlyer":
        return FREE_FLYER, np.zeros(3)
    for prefix, kind in (("JointModelR", REVOLUTE), ("JointModelP", PRISMATIC)):
        tail = name[len(prefix):]
        if name.startswith(prefix) and tail in _AXES:
            return kind, np.array(_AXES[tail])
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        axis = np.asarray(jm.extract().axis, dtype=float)
        if abs(np.linalg.norm(axis) - 1.0) > 1e-9:  # (Pinocchio's algorithms assume a unit axis too)
            raise ValueError(f"{name} with a non-unit axis {axis.tolist()}")
        return (REVOLUTE if "Revolute" in name else PRISMATIC), axis
    raise ValueError(name)


@dataclass(frozen=True)
class FlatModel:
    """The arrays of one model (see the module docstring). ``joint_int`` (nj, JOINT_INT.size()) int64,
    ``joint_float`` (nj, JOINT_FLOAT.size()), ``frame_joint`` (nf,) int64 (flat joint index, -1: the
    world), ``frame_float`` (nf, FRAME_FLOAT.size()); ``gravity`` (3,) the model's [m/s^2]."""

    joint_int: np.ndarray
    joint_float: np.ndarray
    frame_joint: np.ndarray
    frame_float: np.ndarray
    frame_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    nq: int
    nv: int
    gravity: np.ndarray

    @property
    def nj(self) -> int:
        return self.joint_int.shape[0]

    def gravity_rows(self, gravity_W: np.ndarray | None = None) -> np.ndarray:
        """``(nj, 3)``: the gravity each joint's subtree feels (only the rows of root joints are
        read); the model's own gravity unless ``gravity_W`` is given."""
        g = self.gravity if gravity_W is None else np.asarray(gravity_W, dtype=float)
        return np.tile(g, (self.nj, 1))


def flatten(model: pin.Model, *, what: str = "model") -> FlatModel:
    """Read ``model`` into a :class:`FlatModel`. Joints other than a free flyer and single-axis
    revolute or prismatic joints are refused, naming the joint."""
    nj = model.njoints - 1
    ji = np.zeros((nj, JOINT_INT.size()), dtype=np.int64)
    jf = np.zeros((nj, JOINT_FLOAT.size()))
    for k in range(1, model.njoints):
        jm = model.joints[k]
        try:
            kind, axis = _joint_kind(jm)
        except ValueError as exc:
            raise ConfigError(f"{what}.joints.{model.names[k]}", str(exc),
                              "a free flyer, or a revolute or prismatic joint about one axis "
                              "(the compiled dynamics; sim.engine: python runs other joints)") from None
        if kind == FREE_FLYER and model.parents[k] != 0:
            raise ConfigError(f"{what}.joints.{model.names[k]}", "free flyer below another joint",
                              "a free flyer only at the root")
        i = k - 1
        ji[i, JOINT_INT.parent] = model.parents[k] - 1
        ji[i, JOINT_INT.type] = kind
        ji[i, JOINT_INT.iq] = jm.idx_q
        ji[i, JOINT_INT.iv] = jm.idx_v
        ji[i, JOINT_INT.nv] = jm.nv
        X = model.jointPlacements[k]
        jf[i, JOINT_FLOAT.slice("axis")] = axis
        jf[i, JOINT_FLOAT.slice("R")] = np.asarray(X.rotation).reshape(9)
        jf[i, JOINT_FLOAT.slice("p")] = np.asarray(X.translation)
        jf[i, JOINT_FLOAT.slice("inertia")] = np.asarray(model.inertias[k].matrix()).reshape(36)
    nf = model.nframes
    fjoint = np.zeros(nf, dtype=np.int64)
    ff = np.zeros((nf, FRAME_FLOAT.size()))
    for f in range(nf):
        fr = model.frames[f]
        fjoint[f] = fr.parentJoint - 1
        ff[f, FRAME_FLOAT.slice("R")] = np.asarray(fr.placement.rotation).reshape(9)
        ff[f, FRAME_FLOAT.slice("p")] = np.asarray(fr.placement.translation)
    return FlatModel(ji, jf, fjoint, ff, tuple(fr.name for fr in model.frames), tuple(model.names[1:]),
                     int(model.nq), int(model.nv), np.asarray(model.gravity.linear, dtype=float).copy())
