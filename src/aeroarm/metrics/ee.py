"""End-effector error against the task target (spec Part 2 E.2).

The logged end-effector point ``ee_*`` is ``p_ee = P + R (p^q_0 + R^q_0 p^0_ee(q))`` (paper eq. 2).
The *task* target keeps the body level at the heading reference::

    p_ee,d = P_d + R_z(psi_d) (p^q_0 + R^q_0 p^0_ee(q_d))        (E.2)
    e_ee   = p_ee - p_ee,d                                         inertial frame W, m

:meth:`aeroarm.models.arm.ArmModel.fk` returns ``p^q_0 + R^q_0 p^0_ee(q)`` directly (the end
effector in the body frame B, mount included), so ``p_ee,d = P_d + R_z(psi_d) fk(q_d)``.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .tables import CM_PER_M, DiffStats, PaperTable, check_same_grid, difference_stats, window_mask

AXES = ("x", "y", "z")


def _arm_of(platform):
    """The :class:`ArmModel` of a Platform (or the ArmModel itself); None for a platform without arm."""
    if platform is None:
        return None
    if hasattr(platform, "fk"):
        return platform
    if hasattr(platform, "arm"):
        return platform.arm
    raise TypeError(f"platform: expected a Platform or an ArmModel, got {type(platform).__name__}")


def _n_joints(cols: dict) -> int:
    n = 0
    while f"ref_q_{n + 1}" in cols:
        n += 1
    return n


#: ``ee_body_targets`` of recent (arm, q_d) pairs: the ideal and disturbed runs of a scenario share
#: their joint reference, so its forward kinematics is computed once for both.
_TARGETS_CACHE: OrderedDict = OrderedDict()
_TARGETS_CACHE_SIZE = 8


def _arm_key(arm) -> bytes:
    """What determines the arm's kinematics: its description (or the object, for other models)."""
    spec = getattr(arm, "spec", None)
    if spec is not None and hasattr(spec, "model_dump_json"):
        return spec.model_dump_json().encode()
    return repr(id(arm)).encode()


def ee_body_targets(arm, q_d: np.ndarray) -> np.ndarray:
    """``p^q_0 + R^q_0 p^0_ee(q_d)`` for each row of ``q_d`` (N, n) -> (N, 3) [m], body frame.

    Rows that repeat (a held joint reference) are computed once, and so is a ``q_d`` already seen
    with the same arm (a small cache keyed by the arm's description and a digest of ``q_d``).
    """
    q_d = np.ascontiguousarray(q_d, dtype=float)
    key = hashlib.sha1(_arm_key(arm) + str(q_d.shape).encode() + q_d.tobytes()).digest()
    hit = _TARGETS_CACHE.get(key)
    if hit is not None:
        _TARGETS_CACHE.move_to_end(key)
        return hit.copy()
    out = np.empty((q_d.shape[0], 3))
    rows: dict[bytes, np.ndarray] = {}
    model, data, frame = getattr(arm, "model", None), getattr(arm, "data", None), getattr(arm, "ee_frame", None)
    fast = isinstance(model, pin.Model) and frame is not None
    for k, row in enumerate(q_d):
        rk = row.tobytes()
        p = rows.get(rk)
        if p is None:
            if fast:  # ArmModel.fk without its copies: one kinematics pass, the EE frame's translation
                pin.framesForwardKinematics(model, data, row)
                p = data.oMf[frame].translation.copy()
            else:
                p = np.asarray(arm.fk(row.copy())[0], dtype=float)
            rows[rk] = p
        out[k] = p
    _TARGETS_CACHE[key] = out.copy()
    while len(_TARGETS_CACHE) > _TARGETS_CACHE_SIZE:
        _TARGETS_CACHE.popitem(last=False)
    return out


def ee_target(result, platform) -> np.ndarray:
    """Task target ``p_ee,d`` (N, 3) [m], inertial (E.2): the logged ``ref_ee_*``, or else computed from
    ``ref_p_*``, ``ref_psi``, ``ref_q_i``.

    ``platform`` is a :class:`~aeroarm.models.platform.Platform` or an
    :class:`~aeroarm.models.arm.ArmModel` (use the controller's nominal model, which has the same
    kinematics as the plant's). Without an arm the target is ``P_d``.
    """
    c = result.columns
    if "ref_ee_x" in c and "ref_ee_y" in c and "ref_ee_z" in c:  # logged by the run (the same formula)
        return np.column_stack([c["ref_ee_x"], c["ref_ee_y"], c["ref_ee_z"]]).astype(float)
    return ee_target_from_references(result, platform)


def ee_target_from_references(result, platform) -> np.ndarray:
    """:func:`ee_target` computed from the references (for a log without ``ref_ee_*``)."""
    c = result.columns
    for k in ("ref_p_x", "ref_p_y", "ref_p_z", "ref_psi"):
        if k not in c:
            raise ValueError(f"ee_target: column {k!r} is not in the log")
    P_d = np.column_stack([c["ref_p_x"], c["ref_p_y"], c["ref_p_z"]]).astype(float)
    arm = _arm_of(platform)
    if arm is None:
        return P_d
    n = int(getattr(arm, "n", _n_joints(c)))
    missing = [f"ref_q_{i + 1}" for i in range(n) if f"ref_q_{i + 1}" not in c]
    if missing:
        raise ValueError(f"ee_target: columns {missing} are not in the log (the arm has {n} joints)")
    q_d = np.column_stack([c[f"ref_q_{i + 1}"] for i in range(n)]) if n else np.zeros((P_d.shape[0], 0))
    p_B = ee_body_targets(arm, q_d)
    psi = np.asarray(c["ref_psi"], dtype=float)
    cs, sn = np.cos(psi), np.sin(psi)
    # R_z(psi_d) p_B, row by row
    rot = np.column_stack([cs * p_B[:, 0] - sn * p_B[:, 1], sn * p_B[:, 0] + cs * p_B[:, 1], p_B[:, 2]])
    return P_d + rot


@dataclass(frozen=True)
class EEError:
    """End-effector error of one run (E.2): ``e_W = p_ee - p_ee,d`` (N, 3) [m], inertial."""

    t: np.ndarray
    e_W: np.ndarray
    p_ee_W: np.ndarray
    p_ee_d_W: np.ndarray

    @property
    def x(self) -> np.ndarray:
        return self.e_W[:, 0]

    @property
    def y(self) -> np.ndarray:
        return self.e_W[:, 1]

    @property
    def z(self) -> np.ndarray:
        return self.e_W[:, 2]

    @property
    def norm(self) -> np.ndarray:
        """``||e_ee||`` (N,) [m]."""
        return np.linalg.norm(self.e_W, axis=1)

    def summary(self, t_min: float | None = None, t_max: float | None = None) -> dict:
        """Mean and max of ``|e_x|, |e_y|, |e_z|`` and of ``||e_ee||`` on ``[t_min, t_max]`` [m]."""
        m = window_mask(self.t, t_min, t_max)
        if not np.any(m):
            raise ValueError(f"no samples with {t_min} <= t <= {t_max} s")
        out: dict = {"n": int(np.count_nonzero(m))}
        for i, a in enumerate(AXES):
            v = np.abs(self.e_W[m, i])
            out[f"mean_abs_{a}_m"] = float(np.mean(v))
            out[f"max_abs_{a}_m"] = float(np.max(v))
        nrm = self.norm[m]
        out["mean_norm_m"] = float(np.mean(nrm))
        out["max_norm_m"] = float(np.max(nrm))
        return out

    @property
    def mean_norm(self) -> float:
        """mean ``||e_ee||`` over all samples [m]."""
        return float(np.mean(self.norm))

    @property
    def max_norm(self) -> float:
        """max ``||e_ee||`` over all samples [m]."""
        return float(np.max(self.norm))


def ee_error(result, platform) -> EEError:
    """End-effector error ``e_ee = ee_* - p_ee,d`` of a run (spec Part 2 E.2), inertial, m.

    Parameters
    ----------
    result : SimResult
        Needs ``t``, ``ee_x ee_y ee_z``, ``ref_p_*``, ``ref_psi`` and ``ref_q_i``.
    platform : Platform or ArmModel
        Gives the arm's forward kinematics (mount included) for the target.
    """
    c = result.columns
    for k in ("t", "ee_x", "ee_y", "ee_z"):
        if k not in c:
            raise ValueError(f"ee_error: column {k!r} is not in the log")
    p_ee = np.column_stack([c["ee_x"], c["ee_y"], c["ee_z"]]).astype(float)
    p_d = ee_target(result, platform)
    return EEError(np.asarray(c["t"], dtype=float), p_ee - p_d, p_ee, p_d)


def ee_difference_table(ideal, disturbed, platform, t_min: float = 0.0, *,
                        t_max: float | None = None) -> PaperTable:
    """E.1 statistic of the end-effector error, disturbed minus ideal (E.2 last sentence), cm.

    Rows ``ee_x ee_y ee_z`` use ``d = e_ee,dist - e_ee,ideal`` per axis; row ``ee_norm`` uses
    ``d = ||e_ee,dist|| - ||e_ee,ideal||``. Raises ``ValueError`` if the time grids differ.
    """
    check_same_grid(ideal.columns["t"], disturbed.columns["t"])
    ei, ed = ee_error(ideal, platform), ee_error(disturbed, platform)
    m = window_mask(ei.t, t_min, t_max)
    if not np.any(m):
        raise ValueError(f"no samples with {t_min} <= t <= {t_max} s")
    rows: list[DiffStats] = []
    for i, a in enumerate(AXES):
        rows.append(difference_stats((ed.e_W[:, i] - ei.e_W[:, i])[m], scale=CM_PER_M, state=f"ee_{a}",
                                     column=f"ee_{a}", unit="cm"))
    rows.append(difference_stats((ed.norm - ei.norm)[m], scale=CM_PER_M, state="ee_norm", column="ee_norm",
                                 unit="cm"))
    return PaperTable(tuple(rows), float(t_min))
