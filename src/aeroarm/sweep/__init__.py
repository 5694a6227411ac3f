"""Monte Carlo and parameter sweeps of a scenario (``aeroarm sweep SPEC --out DIR``).

:mod:`.spec` reads and checks a SPEC and lists its runs, :mod:`.run` runs them into a folder
(chunks as runs finish, resumable, locally in threads or as Dask tasks), :mod:`.report` writes the
page of a finished sweep and :mod:`.stats` holds its interval estimates.
"""

from .run import MACHINE_COLUMNS, RESULTS, run_sweep
from .spec import SweepSpec, load_sweep

__all__ = ["MACHINE_COLUMNS", "RESULTS", "SweepSpec", "load_sweep", "run_sweep"]
