"""Benchmark: wall time of ``aeroarm reproduce --plant both`` (issue 11 target: at most 10 s on 2 cores
with a warm kernel cache), beside the Pinocchio floor measured in the same run (four ``aba`` calls per
1 ms step, the plant's least possible work), so that figures taken on a host of another speed compare
as ratios.

Prints the wall time beside the target, the runs' summed wall time, the CPU time of this process (the
run threads, the analysis, the page) and of the figure worker processes, when the last run finished
(the serial tail after it), the floor before and after (the host's drift during the run), and the wall
time divided by the floor.

Run by hand: ``.venv/bin/python bench/bench_reproduce.py [--processes 2] [--keep DIR]``.

``--against REV`` times another revision back to back instead: a git worktree of ``REV`` and this
tree take turns (``--rounds`` times each, in fresh processes with the same virtual environment, each
tree's kernel cache warmed first, untimed), and the medians, their ratio, the target and the floor
ratio are printed. On a host whose speed drifts, this is the figure to quote for a before/after
comparison.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from bench_plant import bench_floor  # noqa: E402

from aeroarm.reproduce import reproduce  # noqa: E402

TARGET_S = 10.0


ROOT = Path(__file__).resolve().parent.parent
_ONE = """
import sys, time
from pathlib import Path
import aeroarm
src = Path(sys.argv[1]).resolve()
if not Path(aeroarm.__file__).resolve().is_relative_to(src):
    sys.exit(f"imported {aeroarm.__file__}, expected the package under {src}")
t0 = time.perf_counter()  # (from before the import: the command's own start-up counts)
from aeroarm.reproduce import reproduce
last = [0.0]
def progress(done, total, label):
    last[0] = time.perf_counter() - t0
res = reproduce(sys.argv[2], plants=("decoupled", "coupled"), progress=progress)
import resource
cpu = sum(getattr(resource.getrusage(w), f) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
          for f in ("ru_utime", "ru_stime"))
print(time.perf_counter() - t0, last[0], cpu, *[f"{p}={h}/{n}" for p, (h, n) in res.hard.items()])
"""


def _timed(src: Path, out: Path) -> tuple[float, float, float, str]:
    """One ``reproduce --plant both`` with the package under ``src`` (a fresh process): its wall time
    [s] from before the import, when its last run finished [s], its CPU time with its figure workers'
    [s], and the hard claims per plant."""
    env = dict(os.environ, PYTHONPATH=str(src))
    done = subprocess.run([sys.executable, "-c", _ONE, str(src), str(out)], env=env, cwd=out.parent,
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"reproduce with {src} failed:\n{done.stderr[-2000:]}")
    wall, last, cpu, *hard = done.stdout.split()
    return float(wall), float(last), float(cpu), " ".join(hard)


def _warm(src: Path) -> None:
    """Compile the kernels of the tree under ``src`` into its cache (untimed)."""
    env = dict(os.environ, PYTHONPATH=str(src))
    done = subprocess.run([sys.executable, "-m", "aeroarm._jit"], env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"python -m aeroarm._jit with {src} failed:\n{done.stderr[-2000:]}")


def _cpu() -> tuple[float, float]:
    """User + system CPU time [s] of this process and of its finished children (the figure workers)."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime, kids.ru_utime + kids.ru_stime


def _floor() -> float:
    """The floor [s per step]: the median of three 5 s measurements."""
    return statistics.median(bench_floor(5.0, 4) for _ in range(3))


def against(rev: str, rounds: int) -> None:
    """This tree and ``rev`` back to back, ``rounds`` times each, alternating."""
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "baseline"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), rev], check=True,
                       capture_output=True)
        trees = ((rev, tree / "src"), ("this tree", ROOT / "src"))
        try:
            for _, src in trees:
                _warm(src)
            floors = [_floor()]
            walls: dict[str, list[float]] = {rev: [], "this tree": []}
            cpus: dict[str, list[float]] = {rev: [], "this tree": []}
            for i in range(rounds):
                for name, src in trees:
                    wall, last, cpu, hard = _timed(src, Path(tmp) / f"rep_{i}_{name.replace(' ', '_')}")
                    walls[name].append(wall)
                    cpus[name].append(cpu)
                    print(f"{name}: {wall:.1f} s (last run done at {last:.1f} s; CPU {cpu:.1f} s; {hard})", flush=True)
            floors.append(_floor())
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], capture_output=True)
    base, new = statistics.median(walls[rev]), statistics.median(walls["this tree"])
    floor = statistics.mean(floors)
    print(f"median of {rounds}: {rev} {base:.1f} s, this tree {new:.1f} s; this tree / {rev} = {new / base:.3f}")
    cb, cn = statistics.median(cpus[rev]), statistics.median(cpus["this tree"])
    print(f"CPU time with the workers', median: {rev} {cb:.1f} s, this tree {cn:.1f} s; this tree / {rev} = "
          f"{cn / cb:.3f}")
    print(f"this tree: {new:.1f} s against the target of {TARGET_S:g} s (x{new / TARGET_S:.2f}); "
          f"{rev}: x{base / TARGET_S:.2f}")
    print(f"floor (4 aba / step): {1e6 * floors[0]:.2f} us before, {1e6 * floors[1]:.2f} us after; wall / floor: "
          f"this tree {new / floor / 1e6:.2f} M floor-steps, {rev} {base / floor / 1e6:.2f} M (the target is "
          f"{TARGET_S / floor / 1e6:.2f} M on this host)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processes", type=int, default=None, help="worker processes (default: all cores)")
    ap.add_argument("--keep", type=Path, default=None, help="write the reproduction here (default: a temp dir)")
    ap.add_argument("--against", metavar="REV", default=None,
                    help="time this git revision and this tree back to back instead")
    ap.add_argument("--rounds", type=int, default=2, help="with --against: runs of each (default 2)")
    args = ap.parse_args()
    if args.against is not None:
        against(args.against, max(1, args.rounds))
        return
    floor_before = _floor()
    with tempfile.TemporaryDirectory() as tmp:
        out = args.keep or Path(tmp) / "rep"
        t0 = time.perf_counter()
        last_run = [0.0]  # when the last run finished [s from the start]

        def progress(done, total, label):
            last_run[0] = time.perf_counter() - t0

        own0, kids0 = _cpu()
        res = reproduce(out, plants=("decoupled", "coupled"), processes=args.processes, progress=progress)
        wall = time.perf_counter() - t0
        own, kids = (a - b for a, b in zip(_cpu(), (own0, kids0)))
    floor_after = _floor()
    floor = 0.5 * (floor_before + floor_after)
    runs = sum(r.wall_time_s for r in res.runs)
    print(f"aeroarm reproduce --plant both: {wall:.1f} s wall against the target of {TARGET_S:g} s "
          f"(x{wall / TARGET_S:.2f}); {len(res.runs)} runs, summed run wall {runs:.1f} s")
    print(f"CPU time: {own:.1f} s in this process (run threads, analysis, page), {kids:.1f} s in the figure workers; "
          f"{own + kids:.1f} s in all, {(own + kids) / wall:.2f} cores busy on average")
    print(f"the last run finished at {last_run[0]:.1f} s; tables, claims and page took {wall - last_run[0]:.1f} s "
          "after it")
    print(f"floor (4 aba / step): {1e6 * floor_before:.2f} us before, {1e6 * floor_after:.2f} us after")
    print(f"wall / floor: {wall / floor / 1e6:.2f} M floor-steps (the target is {TARGET_S / floor / 1e6:.2f} M "
          f"on this host)")
    for plant, (held, total) in res.hard.items():
        print(f"{plant}: {held} of {total} hard claims hold")


if __name__ == "__main__":
    main()
