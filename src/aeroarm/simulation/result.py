"""The result of a run: log columns, status, message; saved as Parquet + JSON, loaded without pickle."""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..config import atomic_write_bytes, atomic_write_text

# Exit statuses (every one has a check in the loop and a test).
COMPLETED = "completed"
DIVERGED = "diverged"  # NaN or inf in the state
TILT_LIMIT = "tilt_limit"
GROUND_STRIKE = "ground_strike"
STATE_BOUND = "state_bound"
JOINT_LIMIT = "joint_limit"  # a joint past its position limit or qd_max, with sim.joint_limits = end
CONTROLLER_ERROR = "controller_error"  # a numerical failure in a control law (CONTROLLER_NUMERICAL_ERRORS)
INTERRUPTED = "interrupted"  # Ctrl-C or SIGTERM: the run stopped where it was, its log kept
INCOMPLETE = "incomplete"  # written while the run goes; left so by a run killed outright (SIGKILL)
STATUSES = (COMPLETED, DIVERGED, TILT_LIMIT, GROUND_STRIKE, STATE_BOUND, JOINT_LIMIT, CONTROLLER_ERROR,
            INTERRUPTED, INCOMPLETE)

#: What a control law's arithmetic raises on a state or gain it cannot handle (a division by zero, a
#: singular matrix in a solve, a floating-point trap under ``numpy.seterr(all="raise")``): the run ends
#: with status ``controller_error``, not a traceback. Any other exception in a law is a bug and is raised.
CONTROLLER_NUMERICAL_ERRORS = (ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError)


def controller_error_message(controller, exc: BaseException) -> str:
    """``controller ndobc+ndob: float division by zero (ZeroDivisionError)``: the controller by its
    name (``uav+arm``), the exception by its message and type."""
    name = getattr(controller, "name", None) or type(controller).__name__
    text = str(exc).splitlines()[0] if str(exc) else ""
    if len(text) > 200:
        text = text[:197] + "..."
    kind = type(exc).__name__
    return f"controller {name}: {text} ({kind})" if text else f"controller {name}: {kind}"


@dataclass
class SimResult:
    """Columns of the log (name -> 1-D array, one entry per logged sample) and how the run ended."""

    columns: dict[str, np.ndarray]
    status: str
    message: str
    t_end: float
    meta: dict = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.columns["t"]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def stack(self, *names: str) -> np.ndarray:
        """Columns side by side, shape (N, len(names))."""
        return np.column_stack([self.columns[n] for n in names])

    # -- files ------------------------------------------------------------------------------------
    def to_table(self) -> pa.Table:
        meta = {b"aeroarm": json.dumps({"status": self.status, "message": self.message, "t_end": self.t_end,
                                         **self.meta}, sort_keys=True).encode()}
        table = pa.table({k: pa.array(v) for k, v in self.columns.items()})
        return table.replace_schema_metadata(meta)

    def save_parquet(self, path: str | Path) -> None:
        """Write the log atomically (temporary file, then rename)."""
        buf = io.BytesIO()
        table = self.to_table()
        # Float columns byte-stream split (each byte of the IEEE value in its own stream) compress
        # well with zstd; dictionary encoding, which never pays off for such data, is off. A 30 s log
        # at 1 kHz: 17 MB written in 0.07 s, against 27 MB in 0.23 s with the defaults.
        floats = {f.name: "BYTE_STREAM_SPLIT" for f in table.schema if pa.types.is_floating(f.type)}
        pq.write_table(table, buf, compression="zstd", use_dictionary=False, column_encoding=floats or None)
        atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load_parquet(cls, path: str | Path) -> "SimResult":
        table = pq.read_table(path)
        info = json.loads((table.schema.metadata or {}).get(b"aeroarm", b"{}"))
        cols = {name: table.column(name).to_numpy() for name in table.column_names}
        status = info.pop("status", "unknown")
        message = info.pop("message", "")
        t_end = info.pop("t_end", float(cols["t"][-1]) if len(cols.get("t", [])) else 0.0)
        return cls(cols, status, message, t_end, info)


def write_summary(path: str | Path, summary: dict) -> None:
    """Write ``summary`` as strict JSON (RFC 8259: no bare NaN or Infinity).

    The summary's producer writes ``null`` and a reason for what it cannot compute; a non-finite
    float that still reaches this point is a bug, raised here rather than written as invalid JSON.
    """
    atomic_write_text(path, json.dumps(summary, indent=2, sort_keys=True, allow_nan=False) + "\n")
