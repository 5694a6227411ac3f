"""Metrics: pure functions of :class:`~aeroarm.simulation.result.SimResult` objects (spec Part 2 E).

- :mod:`.tables`: the statistic of Tables 1-4 (E.1), ideal vs disturbed, cm / deg;
- :mod:`.ee`: the end-effector error against the task target (E.2);
- :mod:`.signals`: helpers for the claims (E.3): RMS, windows, dominant frequency, the tilt that
  cancels a lateral force, lumped disturbances in the controller's model.
"""

from .ee import EEError, ee_body_targets, ee_difference_table, ee_error, ee_target
from .signals import (
    DominantFrequency,
    cancel_tilt,
    columns,
    dominant_frequency,
    in_window,
    lumped_force_eq,
    lumped_joint_torque_eq,
    lumped_moment_eq,
    max_abs,
    mean_abs,
    mean_cancel_tilt,
    relative_rms_error,
    rms,
    rms_window,
    rotations_from_quat,
    time_derivative,
    vector_columns,
)
from .tables import (
    STATE_COLUMNS,
    UAV_STATES,
    DiffStats,
    PaperTable,
    check_same_grid,
    difference_stats,
    joint_states,
    paper_table,
    sd_over_mean,
    state_column,
    state_kind,
    tables_rows,
    window_mask,
)

__all__ = [
    "STATE_COLUMNS", "UAV_STATES", "DiffStats", "DominantFrequency", "EEError", "PaperTable",
    "cancel_tilt", "check_same_grid", "columns", "difference_stats", "dominant_frequency",
    "ee_body_targets", "ee_difference_table", "ee_error", "ee_target", "in_window", "joint_states",
    "lumped_force_eq", "lumped_joint_torque_eq", "lumped_moment_eq", "max_abs", "mean_abs",
    "mean_cancel_tilt", "paper_table", "relative_rms_error", "rms", "rms_window", "rotations_from_quat",
    "sd_over_mean", "state_column", "state_kind", "tables_rows", "time_derivative", "vector_columns",
    "window_mask",
]
