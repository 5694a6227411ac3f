"""Signal helpers for the paper claims (spec Part 2 E.3): RMS, windows, spectra, tilt bounds and
the lumped disturbance "in the controller's model" computed from plant data.

All functions are pure (NumPy only, plus the arm model's dynamics for
:func:`lumped_joint_torque_eq`). Units are SI unless a name or docstring says otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .ee import _arm_of
from .tables import sd_over_mean, window_mask  # noqa: F401  (sd_over_mean: one home, re-exported)

G_DEFAULT = 9.81  # m/s^2, spec Part 2 conventions

#: Largest relative spread of the sample interval accepted as uniform sampling (spectra).
UNIFORM_DT_RTOL = 1e-6


# -- columns and windows ----------------------------------------------------------------------------
def columns(result, names: Sequence[str]) -> np.ndarray:
    """Columns ``names`` of a result side by side, shape (N, len(names)); clear error when missing."""
    missing = [n for n in names if n not in result.columns]
    if missing:
        raise ValueError(f"columns {missing} are not in the log (it has {len(result.columns)} columns, "
                         f"e.g. {list(result.columns)[:6]})")
    return np.column_stack([np.asarray(result.columns[n], dtype=float) for n in names])


def vector_columns(prefix: str, n: int | None = None, labels: str = "xyz") -> list[str]:
    """``prefix_x, prefix_y, prefix_z`` (``n`` None) or ``prefix_1 .. prefix_n``."""
    if n is None:
        return [f"{prefix}_{a}" for a in labels]
    return [f"{prefix}_{i + 1}" for i in range(n)]


def rms(x, axis: int | None = None) -> float | np.ndarray:
    """Root mean square ``sqrt(mean(x^2))`` (over all entries, or along ``axis``)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        raise ValueError("rms: empty input")
    out = np.sqrt(np.mean(x * x, axis=axis))
    return float(out) if np.ndim(out) == 0 else out


def in_window(t, x, t_min: float | None = None, t_max: float | None = None) -> np.ndarray:
    """The samples of ``x`` (first axis = time) with ``t_min <= t <= t_max``; error if none."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.shape[0] != t.shape[0]:
        raise ValueError(f"signal has {x.shape[0]} samples, time has {t.shape[0]}")
    m = window_mask(t, t_min, t_max)
    if not np.any(m):
        span = f"{t[0]:g} .. {t[-1]:g}" if t.size else "empty"
        raise ValueError(f"no samples with {t_min} <= t <= {t_max} s (time spans {span} s)")
    return x[m]


def max_abs(t, x, t_min: float | None = None, t_max: float | None = None) -> float:
    """``max |x|`` over the window ``[t_min, t_max]`` [s] (all components of a 2-D ``x``)."""
    return float(np.max(np.abs(in_window(t, x, t_min, t_max))))


def rms_window(t, x, t_min: float | None = None, t_max: float | None = None) -> float:
    """RMS of ``x`` over the window ``[t_min, t_max]`` [s]."""
    return rms(in_window(t, x, t_min, t_max))


def mean_abs(t, x, t_min: float | None = None, t_max: float | None = None) -> float:
    """mean ``|x|`` over the window ``[t_min, t_max]`` [s]."""
    return float(np.mean(np.abs(in_window(t, x, t_min, t_max))))


def relative_rms_error(t, estimate, truth, t_min: float | None = None, t_max: float | None = None) -> float:
    """``RMS(estimate - truth) / RMS(truth)`` on the window (E.3 item 10: ``<= 0.3`` for NDOB).

    ``estimate`` and ``truth`` have the same shape (N,) or (N, k); the RMS is over all components.
    """
    est = in_window(t, estimate, t_min, t_max)
    tru = in_window(t, truth, t_min, t_max)
    if est.shape != tru.shape:
        raise ValueError(f"estimate has shape {est.shape}, truth {tru.shape}")
    den = rms(tru)
    return float(rms(est - tru) / den) if den > 0 else float("inf")


# -- spectra ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DominantFrequency:
    """Peak of an amplitude spectrum: ``frequency_hz`` (refined, or the bin centre),
    ``bin_hz`` (the peak bin), ``resolution_hz = 1 / (N dt)`` and the peak's amplitude (signal unit,
    window-corrected estimate of a sinusoid's amplitude)."""

    frequency_hz: float
    bin_hz: float
    resolution_hz: float
    amplitude: float


def dominant_frequency(t, x, *, t_min: float | None = None, t_max: float | None = None,
                       f_min: float = 0.0, f_max: float | None = None,
                       refine: bool = True) -> DominantFrequency:
    """Frequency of the largest peak of the amplitude spectrum of ``x(t)`` (E.3 item 7).

    The mean is removed and a Hann window applied; the DC bin and bins outside
    ``(f_min, f_max]`` [Hz] are ignored. With ``refine`` the peak is located between bins by a
    parabola through the log magnitudes of the peak bin and its neighbours (error well below the
    resolution for a clean sinusoid). Sampling must be uniform.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"dominant_frequency: expected a 1-D signal, got shape {x.shape}")
    m = window_mask(t, t_min, t_max)
    t, x = t[m], x[m]
    if t.size < 8:
        raise ValueError(f"dominant_frequency: {t.size} samples in the window, expected at least 8")
    dts = np.diff(t)
    dt = float(np.mean(dts))
    if dt <= 0 or np.max(np.abs(dts - dt)) > UNIFORM_DT_RTOL * dt + 1e-12:
        raise ValueError("dominant_frequency: non-uniform sampling (expected a constant log interval)")
    if not np.all(np.isfinite(x)):
        raise ValueError("dominant_frequency: non-finite samples in the window")
    n = x.size
    w = np.hanning(n)
    X = np.abs(np.fft.rfft((x - np.mean(x)) * w))
    f = np.fft.rfftfreq(n, dt)
    res = 1.0 / (n * dt)
    ok = f > max(f_min, 0.0)
    if f_max is not None:
        ok &= f <= f_max
    if not np.any(ok):
        raise ValueError(f"dominant_frequency: no frequency bin in ({f_min}, {f_max}] Hz")
    idx = np.flatnonzero(ok)
    k = int(idx[np.argmax(X[idx])])
    fk = float(f[k])
    amp = float(2.0 * X[k] / np.sum(w))
    if refine and 0 < k < len(X) - 1 and X[k - 1] > 0 and X[k + 1] > 0 and X[k] > 0:
        a, b, c = np.log(X[k - 1]), np.log(X[k]), np.log(X[k + 1])
        den = a - 2.0 * b + c
        delta = 0.5 * (a - c) / den if den != 0 else 0.0
        delta = float(np.clip(delta, -0.5, 0.5))
        return DominantFrequency(fk + delta * res, fk, res, amp)
    return DominantFrequency(fk, fk, res, amp)


# -- tilt needed to reject a lateral force (E.3 item 6) ---------------------------------------------
def cancel_tilt(force, mass: float, g: float = G_DEFAULT):
    """Tilt [rad] whose thrust component cancels a lateral force: ``arctan(F / (m g))``.

    ``force`` [N] (scalar or array), ``mass`` [kg] (the total plant mass), ``g`` [m/s^2].
    """
    if mass <= 0 or g <= 0:
        raise ValueError(f"cancel_tilt: mass and g must be positive, got mass={mass}, g={g}")
    out = np.arctan(np.asarray(force, dtype=float) / (mass * g))
    return float(out) if np.ndim(out) == 0 else out


def mean_cancel_tilt(force_amplitude, mass: float, g: float = G_DEFAULT, *, degrees: bool = False):
    """Mean ``|tilt|`` for a sinusoidal lateral force: ``(2/pi) arctan(F / (m_pl g))`` (E.3 item 6).

    ``force_amplitude`` [N] is the sinusoid's amplitude (``dist.uav_force``: ``F_y`` for roll,
    ``F_x`` for pitch), ``mass`` [kg] the total plant mass of the disturbed run. ``2/pi`` is the
    mean of ``|sin|``. Returns rad, or deg with ``degrees=True`` (Tables 1-2 are in deg).
    E.3 item 6 asserts ``Mean(phi) in [0.5, 1.5]`` times this value.
    """
    out = (2.0 / math.pi) * np.asarray(cancel_tilt(force_amplitude, mass, g))
    if degrees:
        out = np.degrees(out)
    return float(out) if np.ndim(out) == 0 else out


# -- lumped disturbances in the controller's model (E.3 item 10) ------------------------------------
def rotations_from_quat(result) -> np.ndarray:
    """``R_WB`` (N, 3, 3) from the log's ``quat_x quat_y quat_z quat_w`` (normalised per sample)."""
    q = columns(result, ["quat_x", "quat_y", "quat_z", "quat_w"])
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    R = np.empty((q.shape[0], 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - z * w)
    R[:, 0, 2] = 2 * (x * z + y * w)
    R[:, 1, 0] = 2 * (x * y + z * w)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - x * w)
    R[:, 2, 0] = 2 * (x * z - y * w)
    R[:, 2, 1] = 2 * (y * z + x * w)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def time_derivative(t, x) -> np.ndarray:
    """``dx/dt`` along the first axis: central differences inside, one-sided at both ends."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.size < 2:
        raise ValueError(f"time_derivative: {t.size} samples, expected at least 2")
    return np.gradient(x, t, axis=0)


def lumped_force_eq(result, m_hat: float, *, g: float = G_DEFAULT, force_prefix: str = "app_f") -> np.ndarray:
    """``Delta_p^eq = m_hat v_dot - R f_B + m_hat g e3`` (N, 3) [N], inertial (E.3 item 10).

    The lumped force the controller's model ``m_hat v_dot = R f_B - m_hat g e3 + Delta_p`` needs
    to explain the plant data: injected disturbance + model mismatch + coupling. ``v_dot`` by
    central differences of the logged ``v_*`` (one-sided at the first and last samples, so use
    the interior); ``f_B`` is the logged *body* force ``app_f_*`` (under-actuated: ``[0, 0, f]``,
    so ``R f_B = f R e3``), rotated by ``R`` from ``quat_*``.
    """
    t = np.asarray(result.columns["t"], dtype=float)
    v = columns(result, vector_columns("v"))
    f_B = columns(result, vector_columns(force_prefix))
    R = rotations_from_quat(result)
    f_W = np.einsum("kij,kj->ki", R, f_B)
    out = m_hat * time_derivative(t, v) - f_W
    out[:, 2] += m_hat * g
    return out


def lumped_moment_eq(result, J_hat, *, moment_prefix: str = "app_M") -> np.ndarray:
    """``Delta_o^eq = J_hat w_dot + w x J_hat w - M_B`` (N, 3) [N m], body frame.

    From ``J w_dot = M - w x J w + Delta_o`` with the logged body rates ``w_*`` and the applied
    body moment ``app_M_*``; ``J_hat`` is a 3x3 matrix or its diagonal [kg m^2].
    """
    J = np.asarray(J_hat, dtype=float)
    J = np.diag(J) if J.ndim == 1 else J
    t = np.asarray(result.columns["t"], dtype=float)
    w = columns(result, vector_columns("w"))
    M = columns(result, vector_columns(moment_prefix))
    Jw = w @ J.T
    return time_derivative(t, w) @ J.T + np.cross(w, Jw) - M


def lumped_joint_torque_eq(result, arm, *, attitude_gravity: bool = True,
                           torque_prefix: str = "app_tau") -> np.ndarray:
    """``Delta_m^eq = H_hat q_dd + C_hat q_d + G_hat - tau`` (N, n) [N m] (E.3 item 10).

    ``arm`` is the controller's :class:`~aeroarm.models.arm.ArmModel` (or a Platform, whose arm is
    used); ``q_dd`` by central differences of the logged ``qd_i``; ``tau`` the applied torques
    ``app_tau_i``. With ``attitude_gravity`` the gravity torques use the UAV attitude
    (``G(q, R)`` from ``quat_*``), otherwise a level base (``G(q)``).
    """
    arm = _arm_of(arm)
    if arm is None:
        raise ValueError("lumped_joint_torque_eq: the platform has no arm")
    n = int(arm.n)
    t = np.asarray(result.columns["t"], dtype=float)
    q = columns(result, vector_columns("q", n))
    qd = columns(result, vector_columns("qd", n))
    tau = columns(result, vector_columns(torque_prefix, n))
    qdd = time_derivative(t, qd)
    R = rotations_from_quat(result) if attitude_gravity else None
    out = np.empty((t.size, n))
    # H q_dd + C q_d + G in one pass: Pinocchio's RNEA with the gravity of the attitude, R^T (-g e3)
    # (C q_d is the same vector for every admissible C; the tests compare with H, C, G term by term).
    model = arm.model.copy()
    data = model.createData()
    g = float(arm.g)
    model.gravity = pin.Motion(np.array([0.0, 0.0, -g]), np.zeros(3))  # level (attitude_gravity=False)
    z3 = np.zeros(3)
    q, qd, qdd = np.ascontiguousarray(q), np.ascontiguousarray(qd), np.ascontiguousarray(qdd)
    for k in range(t.size):
        if R is not None:
            model.gravity = pin.Motion(-g * R[k][2], z3)  # R^T (-g e3): minus g times R's third row
        out[k] = pin.rnea(model, data, q[k], qd[k], qdd[k])
    out -= tau
    return out
