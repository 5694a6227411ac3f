"""``aeroarm reproduce``: the paper's section 4 end to end (spec Part 2 D, E).

:func:`reproduce` runs every scenario of the paper's section 4 (helix ideal and disturbed for the
four helix scenarios, hover sampling) on each requested plant, computes Tables 1-4 with the paper's
numbers beside ours, the end-effector statistics, the figures and the claims of E.3 items 5-17, and
writes one self-contained ``index.html``. :func:`main_reproduce` is the command-line entry point.

Modules: :mod:`.jobs` (the runs and their execution over processes), :mod:`.data` (run folders
read back, time windows), :mod:`.tables` (Tables 1-4, E.2), :mod:`.checks` (the claim checks as
pure functions), :mod:`.claims` (the checks applied to the runs), :mod:`.figures`,
:mod:`.pipeline`.
"""

from .claims import CLAIMS, ClaimOutcome
from .jobs import PLANTS, RunJob, RunRecord, default_progress, paper_jobs, run_jobs
from .pipeline import PLANT_CHOICES, ReproduceResult, main_reproduce, plants_of, reproduce

__all__ = [
    "CLAIMS", "PLANTS", "PLANT_CHOICES", "ClaimOutcome", "ReproduceResult", "RunJob", "RunRecord",
    "default_progress", "main_reproduce", "paper_jobs", "plants_of", "reproduce", "run_jobs",
]
