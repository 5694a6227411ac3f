"""Disturbance models: constants, sinusoids, the 1-cos gust, the branch and the cutting load.

Every class implements :class:`aeroarm.disturbances.base.Disturbance`: ``name``, ``reset(rng)``
and ``add_to(t, ctx, out)``. All of them are deterministic and keyed by time: asking twice at the
same ``t`` and state gives the same wrench. The only state is the :class:`Branch` latch at the
contact time, which :meth:`Branch.reset` clears.

Targets (where a wrench goes in :class:`~aeroarm.disturbances.base.DisturbanceWrench`):

- ``uav_force`` -> ``force_W``: Delta_p, force on the UAV CoM, inertial [N]
- ``uav_moment`` -> ``moment_B``: Delta_o, moment on the UAV, body frame [N m]
- ``joint`` -> ``joint``: Delta_m, joint torques [N m]
- ``ee_force`` -> ``F_ee_W``: force at the end-effector point, inertial [N]

Sources: spec Part 1 F (branch, [P36-P37] corrected) and Part 2 Table D (``dist.*``,
``hover.gust``, ``hover.branch``). Phases are in radians, times in s, frequencies in Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Optional, Sequence

import numpy as np

from ..errors import ConfigError
from . import packed as _pk
from .base import DisturbanceBase, DisturbanceContext, DisturbanceWrench

Target = Literal["uav_force", "uav_moment", "joint", "ee_force"]

#: Target name -> attribute of :class:`DisturbanceWrench`.
TARGET_FIELDS: dict[str, str] = {
    "uav_force": "force_W",
    "uav_moment": "moment_B",
    "joint": "joint",
    "ee_force": "F_ee_W",
}

#: Table D sinusoids (spec Part 2 D): target -> (amplitude, frequency [Hz], phase [rad]).
#: ``uav_force`` [N] inertial (``dist.uav_force``), ``uav_moment`` [N m] body (``dist.uav_moment``),
#: ``joint`` [N m] (``dist.arm``, three joints).
TABLE_D_SINUSOIDS: dict[str, tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]] = {
    "uav_force": ((8.0, 10.0, 8.0), (0.20, 0.25, 0.30), (0.0, math.pi / 4, math.pi / 2)),
    "uav_moment": ((0.5, 0.5, 0.15), (0.5, 0.4, 0.3), (0.0, math.pi / 3, 2 * math.pi / 3)),
    "joint": ((0.20, 0.40, 0.15), (0.5, 0.8, 1.0), (0.0, math.pi / 3, 2 * math.pi / 3)),
}

#: Largest axial stiffness of a grasped branch [N/m] (spec Part 1 F: k_ax ~ EA/L is stiff; cap for stability).
K_AX_MAX = 1.0e4
#: Default clamp of the branch elevation in sec(theta_b) [rad] (spec Part 1 F: |theta_b| <= 80 deg).
THETA_MAX_DEFAULT = math.radians(80.0)
#: Below this lever arm [m] the branch direction is undefined and the branch exerts no force.
L_MIN = _pk.L_MIN

_TWO_PI = 2.0 * math.pi

_NO_STATE = np.zeros(0)  # the state of a stateless disturbance


def _add_one(kind: int, p: np.ndarray, state: np.ndarray, t: float, ctx: DisturbanceContext,
             out: DisturbanceWrench) -> int:
    """One disturbance's wrench at ``t`` added into ``out`` by :func:`aeroarm.disturbances.packed.add_one`
    (compiled when the kernels are on): the source the packed engine runs. Returns its code."""
    status = np.zeros(1)
    _pk.ADD_ONE.call(_pk.ADD_ONE.get(), (kind, p, state, float(t), ctx.p_W, ctx.R_WB, ctx.v_W, ctx.w_B, ctx.q,
                                         ctx.qd, ctx.p_ee_W, ctx.v_ee_W, out.force_W, out.moment_B, out.joint,
                                         out.F_ee_W, out.tau_ee_W, status))
    return int(status[0])


def _target_field(target: str) -> str:
    try:
        return TARGET_FIELDS[target]
    except KeyError:
        raise ConfigError("target", target, f"one of {', '.join(TARGET_FIELDS)}") from None


def _vec(value, name: str, size: Optional[int] = None) -> np.ndarray:
    """A finite 1-D float array (a copy), of length ``size`` if given."""
    a = np.array(value, dtype=float).reshape(-1) if np.ndim(value) else np.array([float(value)])
    if size is not None and a.shape != (size,):
        raise ConfigError(name, list(np.atleast_1d(value)), f"{size} values")
    if not np.all(np.isfinite(a)):
        raise ConfigError(name, a.tolist(), "finite numbers")
    return a


def _unit(value, name: str) -> np.ndarray:
    a = _vec(value, name, 3)
    n = math.sqrt(float(a @ a))
    if n < 1e-12:
        raise ConfigError(name, a.tolist(), "a non-zero 3-vector (it is normalised)")
    return a / n


def _window(t_start: float, t_stop: Optional[float]) -> tuple[float, float]:
    t0 = float(t_start)
    t1 = math.inf if t_stop is None else float(t_stop)
    if not math.isfinite(t0):
        raise ConfigError("t_start", t_start, "a finite time [s]")
    if not t1 > t0:
        raise ConfigError("t_stop", t_stop, f"a time after t_start = {t0} s")
    return t0, t1


class Constant(DisturbanceBase):
    """A constant wrench switched on over ``[t_start, t_stop)``.

    Parameters
    ----------
    force_W : (3,) Delta_p, force on the UAV CoM, inertial [N]
    moment_B : (3,) Delta_o, moment on the UAV, body frame [N m]
    joint : (n,) Delta_m, joint torques [N m]
    F_ee_W : (3,) force at the end-effector point, inertial [N]
    t_start, t_stop : active window [s]; ``t_stop=None`` is never switched off
    scale : multiplies every value
    """

    def __init__(
        self,
        *,
        force_W: Optional[Sequence[float]] = None,
        moment_B: Optional[Sequence[float]] = None,
        joint: Optional[Sequence[float]] = None,
        F_ee_W: Optional[Sequence[float]] = None,
        t_start: float = 0.0,
        t_stop: Optional[float] = None,
        scale: float = 1.0,
        name: str = "constant",
    ):
        self.name = name
        self.t_start, self.t_stop = _window(t_start, t_stop)
        s = float(scale)
        self._parts: list[tuple[str, np.ndarray]] = []
        for field_name, value, size in (
            ("force_W", force_W, 3),
            ("moment_B", moment_B, 3),
            ("joint", joint, None),
            ("F_ee_W", F_ee_W, 3),
        ):
            if value is not None:
                self._parts.append((field_name, s * _vec(value, field_name, size)))
        if not self._parts:
            raise ConfigError("Constant", None, "at least one of force_W, moment_B, joint, F_ee_W")
        parts = dict(self._parts)
        joint_value = parts.get("joint")
        self._joint_k = 0 if joint_value is None else joint_value.shape[0]
        self._p = _pk.CONSTANT_PARAMS.pack(
            _pk.ConstantParams(self.t_start, self.t_stop, self._joint_k, parts.get("force_W"), parts.get("moment_B"),
                               parts.get("F_ee_W"), joint_value), self._joint_k)

    def _check_joints(self, n: int) -> None:
        if self._joint_k not in (0, 1, n):
            raise ConfigError(f"{self.name}.joint", dict(self._parts)["joint"].tolist(),
                              f"{n} values (one per joint) or one value (added to each)")

    def packed(self, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
        """Parameters and state for :func:`~aeroarm.disturbances.packed.add_packed` (``n_joints`` checked)."""
        self._check_joints(n_joints)
        return self._p.copy(), np.zeros(0)

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to restore (stateless)."""

    def add_to(self, t: float, ctx: DisturbanceContext, out: DisturbanceWrench) -> None:
        if self._joint_k > 1:
            self._check_joints(out.joint.shape[0])
        _add_one(_pk.CONSTANT, self._p, _NO_STATE, t, ctx, out)


class Sinusoid(DisturbanceBase):
    """Per-axis sinusoid ``a_i = s * A_i sin(2 pi f_i t + phi_i) + c_i`` on one target.

    Spec Part 2 Table D ``dist.*``: ``Delta_p = F o sin(2 pi f t + phi)`` (``t`` is absolute time,
    not time since ``t_start``).

    Parameters
    ----------
    target : ``uav_force`` | ``uav_moment`` | ``joint`` | ``ee_force`` (module docstring)
    amplitude : (k,) A, in the target's unit [N or N m]
    frequency_hz : (k,) f [Hz]
    phase : (k,) phi [rad], default 0
    offset : (k,) c, in the target's unit, default 0 (not scaled)
    scale : s, multiplies the amplitudes (Table D ``dist.scale``)
    t_start, t_stop : active window [s]
    """

    def __init__(
        self,
        target: Target,
        amplitude: Sequence[float],
        frequency_hz: Sequence[float],
        phase: Optional[Sequence[float]] = None,
        *,
        offset: Optional[Sequence[float]] = None,
        scale: float = 1.0,
        t_start: float = 0.0,
        t_stop: Optional[float] = None,
        name: Optional[str] = None,
    ):
        self.target = target
        self._field = _target_field(target)
        size = None if target == "joint" else 3
        A = _vec(amplitude, "amplitude", size)
        k = A.shape[0]
        f = _vec(frequency_hz, "frequency_hz", k)
        if np.any(f < 0.0):
            raise ConfigError("frequency_hz", f.tolist(), "frequencies >= 0 [Hz]")
        self.amplitude = float(scale) * A
        self.omega = _TWO_PI * f  # [rad/s]
        self.phase = np.zeros(k) if phase is None else _vec(phase, "phase", k)
        self.offset = np.zeros(k) if offset is None else _vec(offset, "offset", k)
        self._has_offset = bool(np.any(self.offset))
        self.t_start, self.t_stop = _window(t_start, t_stop)
        self.name = name or f"sinusoid_{target}"
        self._p = _pk.SINUSOID_PARAMS.pack(
            _pk.SinusoidParams(self.t_start, self.t_stop, _pk.TARGET_CODES[self._field], self._has_offset, k,
                               self.amplitude, self.omega, self.phase, self.offset), k)

    def _check_size(self, n: int) -> None:
        k = self.amplitude.shape[0]
        if k not in (1, n):
            raise ConfigError(f"{self.name}.amplitude", self.amplitude.tolist(),
                              f"{n} values (one per joint) or one value (added to each)")

    def packed(self, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
        """Parameters and state for :func:`~aeroarm.disturbances.packed.add_packed` (``n_joints`` checked)."""
        if self._field == "joint":
            self._check_size(n_joints)
        return self._p.copy(), np.zeros(0)

    @classmethod
    def table_d(cls, target: Target, *, scale: float = 1.0, name: Optional[str] = None) -> "Sinusoid":
        """The Table D sinusoid of ``target`` (``uav_force``, ``uav_moment`` or ``joint``)."""
        if target not in TABLE_D_SINUSOIDS:
            raise ConfigError("target", target, f"one of {', '.join(TABLE_D_SINUSOIDS)} (Table D defaults)")
        A, f, ph = TABLE_D_SINUSOIDS[target]
        return cls(target, A, f, ph, scale=scale, name=name)

    def value(self, t: float) -> np.ndarray:
        """The sinusoid at ``t`` (a new array), ignoring the active window."""
        return self.amplitude * np.sin(self.omega * t + self.phase) + self.offset

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to restore (stateless)."""

    def add_to(self, t: float, ctx: DisturbanceContext, out: DisturbanceWrench) -> None:
        if self._field == "joint" and self.amplitude.shape[0] > 1:
            self._check_size(out.joint.shape[0])
        _add_one(_pk.SINUSOID, self._p, _NO_STATE, t, ctx, out)


def table_d_sinusoids(*, scale: float = 1.0) -> list[Sinusoid]:
    """The three Table D sinusoids (``dist.uav_force``, ``dist.uav_moment``, ``dist.arm``) at ``scale``."""
    return [
        Sinusoid.table_d(t, scale=scale, name=f"dist.{'arm' if t == 'joint' else t}")
        for t in TABLE_D_SINUSOIDS
    ]


class Gust(DisturbanceBase):
    """Discrete "1 - cos" gust on Delta_p (spec Part 2 Table D ``hover.gust``).

    ``Delta_p += (F/2) (1 - cos(2 pi (t - t_g) / T_g)) n_g`` for ``t_g <= t <= t_g + T_g``, else 0.
    Peak ``F`` at ``t_g + T_g/2``; impulse ``F T_g / 2`` [N s].

    Parameters
    ----------
    peak_force : F [N] (times ``scale``)
    direction : (3,) n_g, inertial, normalised here
    t_start : t_g [s]
    duration : T_g > 0 [s]
    target : ``uav_force`` (default) or ``ee_force``
    """

    def __init__(
        self,
        peak_force: float = 10.0,
        direction: Sequence[float] = (2.0, 1.0, 0.0),
        t_start: float = 8.0,
        duration: float = 3.0,
        *,
        scale: float = 1.0,
        target: Literal["uav_force", "ee_force"] = "uav_force",
        name: str = "gust",
    ):
        if target not in ("uav_force", "ee_force"):
            raise ConfigError("target", target, "uav_force or ee_force")
        self._field = _target_field(target)
        T = float(duration)
        if not (math.isfinite(T) and T > 0.0):
            raise ConfigError("duration", duration, "a positive gust duration T_g [s]")
        F = float(peak_force) * float(scale)
        if not math.isfinite(F):
            raise ConfigError("peak_force", peak_force, "a finite force [N]")
        self.n_g = _unit(direction, "direction")
        self.peak_force = F  # [N]
        self.half_force = 0.5 * F * self.n_g  # (F/2) n_g [N]
        self.t_g = float(t_start)
        if not math.isfinite(self.t_g):
            raise ConfigError("t_start", t_start, "a finite time [s]")
        self.T_g = T
        self.name = name
        self._p = _pk.GUST_PARAMS.pack(_pk.GustParams(_pk.TARGET_CODES[self._field], self.t_g, T, self.half_force))

    def magnitude(self, t: float) -> float:
        """``(F/2)(1 - cos(2 pi (t - t_g)/T_g))`` inside the gust, else 0 [N]."""
        return 0.5 * self.peak_force * _pk.gust_shape(t, self.t_g, self.T_g)

    def packed(self, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
        """Parameters and state for :func:`~aeroarm.disturbances.packed.add_packed`."""
        return self._p.copy(), np.zeros(0)

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to restore (stateless)."""

    def add_to(self, t: float, ctx: DisturbanceContext, out: DisturbanceWrench) -> None:
        _add_one(_pk.GUST, self._p, _NO_STATE, t, ctx, out)


class CuttingLoad(DisturbanceBase):
    """A force switched on with a linear onset and released at once (Table D ``hover.branch``).

    ``F(t) = s * F0 * min(1, (t - t_start)/onset)`` for ``t_start <= t < t_stop``, else 0.
    Table D: ``F0 = [6, 0, 0]`` N inertial at the EE, on ``[16, 20)`` s, 0.5 s onset.

    Parameters
    ----------
    force : (3,) F0, inertial [N]
    t_start, t_stop : s; ``t_stop=None`` is never released
    onset : duration of the linear ramp [s], >= 0 (0 is a step)
    target : ``ee_force`` (default) or ``uav_force``
    """

    def __init__(
        self,
        force: Sequence[float] = (6.0, 0.0, 0.0),
        t_start: float = 16.0,
        t_stop: Optional[float] = 20.0,
        onset: float = 0.5,
        *,
        scale: float = 1.0,
        target: Literal["ee_force", "uav_force"] = "ee_force",
        name: str = "cutting_load",
    ):
        if target not in ("uav_force", "ee_force"):
            raise ConfigError("target", target, "ee_force or uav_force")
        self._field = _target_field(target)
        self.force = float(scale) * _vec(force, "force", 3)
        self.t_start, self.t_stop = _window(t_start, t_stop)
        self.onset = float(onset)
        if not (math.isfinite(self.onset) and self.onset >= 0.0):
            raise ConfigError("onset", onset, "a ramp duration >= 0 [s]")
        self.name = name
        self._p = _pk.CUTTING_LOAD_PARAMS.pack(
            _pk.CuttingLoadParams(_pk.TARGET_CODES[self._field], self.t_start, self.t_stop, self.onset, self.force))

    def factor(self, t: float) -> float:
        """Ramp factor in [0, 1] at ``t``."""
        return _pk.cutting_factor(t, self.t_start, self.t_stop, self.onset)

    def packed(self, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
        """Parameters and state for :func:`~aeroarm.disturbances.packed.add_packed`."""
        return self._p.copy(), np.zeros(0)

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing to restore (stateless)."""

    def add_to(self, t: float, ctx: DisturbanceContext, out: DisturbanceWrench) -> None:
        _add_one(_pk.CUTTING_LOAD, self._p, _NO_STATE, t, ctx, out)


# --------------------------------------------------------------------------------------------
# Branch (spec Part 1 F)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CantileverParams:
    """Equivalent-cantilever branch parameters (spec Part 1 F).

    K : base torsional stiffness ``3 E I_a / L`` [N m/rad]
    k : tip stiffness ``3 E I_a / L^3 = K / L^2`` [N/m]
    C : base torsional damping ``2 zeta sqrt(K I_b)`` [N m s/rad]
    I_a : second moment of area ``pi d^4 / 64`` [m^4]
    m_b : branch mass ``rho pi d^2 / 4 L`` [kg]
    I_b : rotational inertia about the base ``m_b L^2 / 3`` (times the foliage factor) [kg m^2]
    """

    K: float
    k: float
    C: float
    I_a: float
    m_b: float
    I_b: float


def cantilever_params(
    diameter: float,
    length: float,
    *,
    youngs_modulus: float = 8.0e9,
    density: float = 900.0,
    damping_ratio: float = 0.05,
    foliage_factor: float = 1.0,
) -> CantileverParams:
    """Stiffness and damping of a branch seen as a cantilever (spec Part 1 F).

    Parameters
    ----------
    diameter : d [m] (small branches: 0.005-0.015)
    length : L, hinge to contact [m]
    youngs_modulus : E [Pa] (green wood 6-12 GPa, default 8 GPa)
    density : rho [kg/m^3] (800-1100, default 900)
    damping_ratio : zeta [-] (0.02-0.15, default 0.05)
    foliage_factor : multiplies I_b (bare 1; 2-5 with foliage)

    Example: d = 10 mm, L = 0.5 m gives K = 23.6 N m/rad, k = 94.2 N/m, C = 0.026 N m s/rad.
    """
    for key, v in (
        ("diameter", diameter),
        ("length", length),
        ("youngs_modulus", youngs_modulus),
        ("density", density),
        ("foliage_factor", foliage_factor),
    ):
        if not (math.isfinite(v) and v > 0.0):
            raise ConfigError(key, v, "a positive finite number")
    if not (math.isfinite(damping_ratio) and damping_ratio >= 0.0):
        raise ConfigError("damping_ratio", damping_ratio, "a damping ratio >= 0")
    d, L = float(diameter), float(length)
    I_a = math.pi * d**4 / 64.0
    K = 3.0 * youngs_modulus * I_a / L
    k = K / L**2
    m_b = density * math.pi * d**2 / 4.0 * L
    I_b = foliage_factor * m_b * L**2 / 3.0
    C = 2.0 * damping_ratio * math.sqrt(K * I_b)
    return CantileverParams(K=K, k=k, C=C, I_a=I_a, m_b=m_b, I_b=I_b)


def _mat2(value, name: str) -> np.ndarray:
    """A 2x2 symmetric positive semi-definite matrix from a scalar, a diagonal pair or a 2x2."""
    a = np.array(value, dtype=float)
    if a.ndim == 0:
        M = float(a) * np.eye(2)
    elif a.shape == (2,):
        M = np.diag(a)
    elif a.shape == (2, 2):
        M = a
    else:
        raise ConfigError(
            name, np.asarray(value).tolist(), "a scalar, a diagonal [theta, phi] pair or a 2x2 matrix"
        )
    if not np.all(np.isfinite(M)):
        raise ConfigError(name, M.tolist(), "finite numbers")
    if abs(M[0, 1] - M[1, 0]) > 1e-12 * max(1.0, float(np.abs(M).max())):
        raise ConfigError(name, M.tolist(), "a symmetric 2x2 matrix")
    if np.linalg.eigvalsh(M)[0] < -1e-12 * max(1.0, float(np.abs(M).max())):
        raise ConfigError(name, M.tolist(), "a positive semi-definite matrix (eigenvalues >= 0)")
    return M


def _angles(u: np.ndarray) -> tuple[float, float]:
    """Elevation theta and azimuth phi [rad] of a direction (spec Part 1 F)."""
    return _pk.branch_angles(float(u[0]), float(u[1]), float(u[2]))


class Branch(DisturbanceBase):
    """A branch in contact with the end effector (spec Part 1 F, [P36-P37] corrected).

    The branch is a massless rigid rod hinged at ``p_B`` with a 2-axis torsional spring-damper.
    With ``r = p_ee - p_B``, ``L = |r|``, ``u = r/L = [c_th c_ph, c_th s_ph, s_th]``:

    * ``model="paper"``: ``tau_b = K_b delta + C_b delta_dot`` with
      ``delta = [theta_b - theta_0, wrap(phi_b - phi_0)]``,
      ``[F_c_th; F_c_ph] = (1/L) diag(1, sec theta_b) tau_b`` (theta_b clamped to ``theta_max`` in the
      sec and in ``phi_dot = e_ph . r_dot / (L cos theta_b)``), and
      ``F_ee = -(F_c_th e_th + F_c_ph e_ph)``. Conservative part: ``F_ee = -grad_p (1/2) delta^T K_b delta``.
    * ``model="isotropic"``: ``F_ee = -(I - u u^T)(K (p_ee - p_rest) + C p_ee_dot) / L^2`` with
      ``p_rest = p_B + L u_0`` (``L`` the current lever arm, so a radial motion bends nothing).
      Conservative part: ``F_ee = K (I - u u^T) u_0 / L = -grad_p K (1 - u . u_0)``; it matches the
      paper model for a horizontal branch to second order in the deflection.
    * ``k_ax > 0`` (grasp only): ``F_ee += -k_ax (L - L_g) u``, ``L_g`` latched at the contact time.

    Contact: no force before ``t_contact``; ``mode="grasp"`` is bilateral after it; ``mode="push"``
    applies ``F_ee`` only while ``n_c . F_ee <= 0`` (``n_c`` the approach direction), otherwise
    releases; no force from ``cut_time`` on. No moment is transmitted.

    Geometry: give the hinge either absolutely (``p_B_W``) or as ``offset_W``, relative to the EE
    position latched at ``t_contact`` (``p_B = p_ee(t_c) + offset_W``). With an offset the branch is
    at rest at contact: ``u_0 = -offset/|offset|`` (a given ``u0`` must agree). With ``p_B_W`` and no
    ``u0``, the rest direction is latched at contact (at rest at contact too).

    Parameters
    ----------
    K_b : torsional stiffness [N m/rad]: scalar, diagonal ``[K_th, K_ph]`` or symmetric 2x2
    C_b : torsional damping [N m s/rad], same forms (default 0)
    model : ``"paper"`` or ``"isotropic"`` (needs isotropic K_b, C_b)
    mode : ``"grasp"`` or ``"push"``
    t_contact : t_c [s]
    cut_time : time of the cut [s] or None
    p_B_W : (3,) hinge, inertial [m]
    offset_W : (3,) hinge relative to ``p_ee(t_c)``, inertial [m]
    u0 : (3,) rest direction from hinge to contact (normalised here)
    k_ax : axial stiffness [N/m], 0 <= k_ax <= K_AX_MAX, grasp mode only
    n_c : (3,) approach direction for ``push`` (normalised here)
    theta_max : clamp of |theta_b| in sec(theta_b) [rad], in (0, pi/2)
    """

    needs_ee = True  # reads the end-effector position and velocity

    def __init__(
        self,
        *,
        K_b,
        C_b=0.0,
        model: Literal["paper", "isotropic"] = "paper",
        mode: Literal["grasp", "push"] = "grasp",
        t_contact: float = 0.0,
        cut_time: Optional[float] = None,
        p_B_W: Optional[Sequence[float]] = None,
        offset_W: Optional[Sequence[float]] = None,
        u0: Optional[Sequence[float]] = None,
        k_ax: float = 0.0,
        n_c: Optional[Sequence[float]] = None,
        theta_max: float = THETA_MAX_DEFAULT,
        name: str = "branch",
    ):
        self.name = name
        if model not in ("paper", "isotropic"):
            raise ConfigError("model", model, "paper or isotropic")
        if mode not in ("grasp", "push"):
            raise ConfigError("mode", mode, "grasp or push")
        self.model, self.mode = model, mode
        K = _mat2(K_b, "K_b")
        C = _mat2(C_b, "C_b")
        if model == "isotropic":
            for key, M in (("K_b", K), ("C_b", C)):
                if M[0, 1] != 0.0 or M[0, 0] != M[1, 1]:
                    raise ConfigError(key, M.tolist(), "an isotropic value (a scalar) for model: isotropic")
        self.K_b, self.C_b = K, C
        self.t_contact = float(t_contact)
        if not math.isfinite(self.t_contact):
            raise ConfigError("t_contact", t_contact, "a finite time [s]")
        self.cut_time = math.inf if cut_time is None else float(cut_time)
        if not self.cut_time > self.t_contact:
            raise ConfigError("cut_time", cut_time, f"a time after t_contact = {self.t_contact} s")
        if (p_B_W is None) == (offset_W is None):
            raise ConfigError(
                "p_B_W", p_B_W, "exactly one of p_B_W (absolute hinge) or offset_W (relative to p_ee(t_c))"
            )
        self.p_B_W = None if p_B_W is None else _vec(p_B_W, "p_B_W", 3)
        self.offset_W = None if offset_W is None else _vec(offset_W, "offset_W", 3)
        self.u0 = None if u0 is None else _unit(u0, "u0")
        if self.offset_W is not None:
            L0 = math.sqrt(float(self.offset_W @ self.offset_W))
            if L0 < 1e-6:
                raise ConfigError(
                    "offset_W", self.offset_W.tolist(), "a non-zero offset (its length is the lever arm L)"
                )
            u_rest = -self.offset_W / L0
            if self.u0 is not None and float(np.abs(self.u0 - u_rest).max()) > 1e-6:
                raise ConfigError(
                    "u0",
                    self.u0.tolist(),
                    f"-offset/|offset| = {np.round(u_rest, 6).tolist()} "
                    "(the branch is at rest at contact), or omit u0",
                )
            self.u0 = u_rest
        self.k_ax = float(k_ax)
        if not (math.isfinite(self.k_ax) and 0.0 <= self.k_ax <= K_AX_MAX):
            raise ConfigError("k_ax", k_ax, f"an axial stiffness in [0, {K_AX_MAX:g}] N/m")
        if self.k_ax > 0.0 and mode != "grasp":
            raise ConfigError("k_ax", k_ax, "0 unless mode is grasp (axial stiffness needs a grasp)")
        if mode == "push":
            if n_c is None:
                raise ConfigError("n_c", None, "an approach direction (3-vector) for mode push")
            self.n_c = _unit(n_c, "n_c")
        else:
            self.n_c = None if n_c is None else _unit(n_c, "n_c")
        self.theta_max = float(theta_max)
        if not (0.0 < self.theta_max < 0.5 * math.pi):
            raise ConfigError("theta_max", theta_max, "an elevation clamp in (0, pi/2) rad")
        if self.u0 is not None and model == "paper":
            self._check_rest_elevation(self.u0)
        self._p = _pk.BRANCH_PARAMS.pack(_pk.BranchParams(
            _pk.PAPER if model == "paper" else _pk.ISOTROPIC, _pk.GRASP if mode == "grasp" else _pk.PUSH,
            self.t_contact, self.cut_time, self.offset_W, *K.reshape(-1).tolist(), *C.reshape(-1).tolist(), self.k_ax,
            self.n_c, math.cos(self.theta_max), self.theta_max))
        self.reset(None)

    def _check_rest_elevation(self, u0: np.ndarray) -> None:
        th0 = _angles(u0)[0]
        if abs(th0) > self.theta_max:
            raise ConfigError(
                "u0",
                u0.tolist(),
                f"a rest elevation within +-{math.degrees(self.theta_max):g} deg for model: paper "
                "(use model: isotropic for a near-vertical branch)",
            )

    # -- state ------------------------------------------------------------------------------

    def reset(self, rng: Optional[np.random.Generator]) -> None:
        """Forget the contact latch (hinge, rest direction, grasp length)."""
        th0, ph0 = (0.0, 0.0) if self.u0 is None else _angles(self.u0)
        self._s = _pk.BRANCH_STATE.pack(_pk.BranchState(False, self.p_B_W, self.u0, th0, ph0, 0.0))

    def packed(self, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
        """Parameters and state (a copy) for :func:`~aeroarm.disturbances.packed.add_packed`."""
        return self._p.copy(), self._s.copy()

    @property
    def state(self) -> "_pk.BranchState":
        """The latch state (:class:`~aeroarm.disturbances.packed.BranchState`)."""
        return _pk.BRANCH_STATE.unpack(self._s)

    @property
    def latched(self) -> bool:
        """Whether the contact geometry has been latched (after the first call with t >= t_contact)."""
        return self.state.latched

    @property
    def hinge_W(self) -> Optional[np.ndarray]:
        """p_B [m], inertial (None before the latch with a relative hinge)."""
        return self.state.p_B

    def fault_error(self, p_ee_W: np.ndarray) -> ConfigError:
        """The error of a contact that could not be latched with the end effector at ``p_ee_W`` [m]."""
        p_B = self.p_B_W if self.offset_W is None else np.asarray(p_ee_W, dtype=float) + self.offset_W
        r = np.asarray(p_ee_W, dtype=float) - p_B
        L = math.sqrt(float(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]))
        if L < _pk.L_LATCH_MIN:
            return ConfigError("p_B_W", p_B.tolist(), "a hinge away from the end effector at contact")
        try:
            self._check_rest_elevation(r / L)
        except ConfigError as e:
            return e
        return ConfigError("p_B_W", p_B.tolist(), "a contact geometry that can be latched")

    # -- force ------------------------------------------------------------------------------

    def force(self, t: float, p_ee_W: np.ndarray, v_ee_W: np.ndarray) -> tuple[float, float, float]:
        """F_ee [N], inertial, at ``t`` for the EE at ``p_ee_W`` [m] moving at ``v_ee_W`` [m/s]."""
        z3, z0 = np.zeros(3), np.zeros(0)
        out = DisturbanceWrench(0)
        self.add_to(t, DisturbanceContext(t, z3, np.eye(3), z3, z3, z0, z0, np.asarray(p_ee_W, dtype=float),
                                          np.asarray(v_ee_W, dtype=float)), out)
        return (float(out.F_ee_W[0]), float(out.F_ee_W[1]), float(out.F_ee_W[2]))

    def add_to(self, t: float, ctx: DisturbanceContext, out: DisturbanceWrench) -> None:
        """``F_ee_W += F_ee`` on ``[t_contact, cut_time)`` (:func:`~aeroarm.disturbances.packed.branch_add`);
        the first call in contact latches the geometry."""
        if _add_one(_pk.BRANCH, self._p, self._s, t, ctx, out) != 0:
            raise self.fault_error(ctx.p_ee_W)
