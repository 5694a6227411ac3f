"""The numbers behind tests/test_default_gains.py: the scaled disturbed helix with each paper pair's defaults.

Run by hand: ``.venv/bin/python bench/default_gains_matrix.py [DURATION_S] [quad,octo25] [UAV,...]`` (default
30 s, both UAVs, the UAV controllers ndobc, asmc, pid, geometric). Prints per platform, arm (2, 4, 6 joints) and
pair (each UAV controller with the NDOB and the ASMC arm) the mean UAV position error, the worst joint's mean
error and the fraction of saturated samples (docs/findings.md quotes the pid and geometric rows).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests._scaled import disturbed_helix, platform_file, tracking_errors  # noqa: E402

from aeroarm.scenarios.build import load_and_build, run_built  # noqa: E402


def main() -> None:
    duration = float(sys.argv[1]) if len(sys.argv) > 1 else 30.0
    uavs = sys.argv[2].split(",") if len(sys.argv) > 2 else ["quad", "octo25"]
    ctrls = sys.argv[3].split(",") if len(sys.argv) > 3 else ["ndobc", "asmc", "pid", "geometric"]
    tmp = Path(tempfile.mkdtemp())
    for u in uavs:
        for n in (2, 4, 6):
            f = platform_file(tmp, u, n)
            for uc, ac in ((uc, ac) for uc in ctrls for ac in ("ndob", "asmc")):
                r = run_built(load_and_build(disturbed_helix(f, uc, ac, duration)))
                ep, eq = tracking_errors(r, n)
                print(f"{u:7s} arm{n} {uc:9s}+{ac:5s} {r.status} pos {100 * ep:.2f} cm, worst joint "
                      f"{eq.argmax() + 1}: {eq.max():.2f} deg, saturated {np.mean(r['saturated']):.4f}", flush=True)


if __name__ == "__main__":
    main()
