"""The compiled laws (Numba, aeroarm._jit) and their Python source give the same runs, bit for bit."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from aeroarm import _jit
from aeroarm.controllers import laws_asmc, laws_ndob
from aeroarm.scenarios.build import load_and_build, run_built

SCENARIOS = ["helix_full_ndobc", "helix_under_ndobc", "helix_full_asmc", "helix_under_asmc",
             "hover_sampling_ndobc"]
SCRIPT = """
import sys, numpy as np
from aeroarm.scenarios.build import load_and_build, run_built
out = {}
for name in sys.argv[2:]:
    r = run_built(load_and_build(name, ["sim.duration=0.3"]))
    out[name] = np.column_stack([r[c] for c in sorted(r.columns)])
np.savez(sys.argv[1], **out)
"""


def test_the_laws_are_compiled_unless_switched_off():
    # Compiled by default; AEROARM_JIT=0 in the environment leaves the Python source in place.
    assert _jit.ENABLED == (os.environ.get("AEROARM_JIT", "1") != "0")
    for f in (laws_ndob.uav_step, laws_ndob.ndob_arm_step, laws_asmc.uav_asmc_step, laws_asmc.arm_asmc):
        assert hasattr(f, "py_func") == _jit.ENABLED, f


def test_compiled_and_interpreted_laws_give_identical_runs(tmp_path):
    path = tmp_path / "interpreted.npz"
    env = dict(os.environ, AEROARM_JIT="0")
    subprocess.run([sys.executable, "-c", SCRIPT, str(path), *SCENARIOS], check=True, env=env, timeout=600)
    ref = np.load(path)
    for name in SCENARIOS:
        r = run_built(load_and_build(name, ["sim.duration=0.3"]))
        got = np.column_stack([r[c] for c in sorted(r.columns)])
        assert np.array_equal(got, ref[name]), name
