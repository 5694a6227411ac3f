"""Running a sweep into its folder: chunks of rows as runs finish, resume, the final table.

The folder ``DIR``::

    DIR/sweep.json        the SPEC's hash, name, run count and columns (written first, atomically)
    DIR/sweep.yaml        the SPEC as written
    DIR/chunks/chunk_000012.parquet   rows of finished runs (each file written whole: tmp + rename)
    DIR/results.parquet   one row per run, sorted by run (written at the end from the chunks)

A run is done when its row is in a chunk file; the rows of the runs going when the process is killed
are lost with it, and a resume (the same command) runs exactly the runs that no chunk holds. A chunk
is written by one process (the one that holds ``DIR/.sweep.lock``), so no run is recorded twice.
The table's values do not depend on the worker count, the scheduler, the order in which runs finish
or a resume: only ``wall_s`` and ``host`` do.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import socket
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .. import __version__
from ..batch import INVALID, run_rows
from ..config import atomic_write_bytes, atomic_write_text, check_output_dir
from ..errors import ConfigError, SimulationError
from ..simulation.result import INTERRUPTED
from ..simulation.rundir import FolderLock
from .progress import SweepProgress
from .spec import Sweep, load_sweep, yaml_value

MANIFEST = "sweep.json"
SPEC_COPY = "sweep.yaml"
CHUNKS = "chunks"
RESULTS = "results.parquet"
LOCK = ".sweep.lock"
#: Columns whose values depend on where and how fast a run went (left out when tables are compared).
MACHINE_COLUMNS = ("wall_s", "host")


def _param_type(values: list) -> pa.DataType:
    if all(isinstance(v, bool) for v in values):
        return pa.bool_()
    if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        return pa.int64()
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return pa.float64()
    return pa.string()


def table_schema(sweep: Sweep) -> pa.Schema:
    """The columns of the results: run, case (with cases), status, message, the parameters under their
    SPEC keys, seed, t_end_s, the metrics, then wall_s and host."""
    fields = [pa.field("run", pa.int64())]
    if sweep.spec.cases:
        fields.append(pa.field("case", pa.string()))
    fields += [pa.field("status", pa.string()), pa.field("message", pa.string())]
    fields += [pa.field(k, _param_type(v)) for k, v in sweep.spec.grid.items()]
    fields += [pa.field(k, pa.float64()) for k in sweep.spec.vary]
    fields += [pa.field("seed", pa.int64()), pa.field("t_end_s", pa.float64())]
    fields += [pa.field(m, pa.float64()) for m in sweep.metrics]
    fields += [pa.field("wall_s", pa.float64()), pa.field("host", pa.string())]
    return pa.schema(fields)


def rows_table(sweep: Sweep, rows: list[dict]) -> pa.Table:
    """The rows of :func:`aeroarm.batch.run_rows` (with ``host``) as a table of :func:`table_schema`."""
    schema = table_schema(sweep)
    cols: dict[str, list] = {f.name: [] for f in schema}
    for row in rows:
        run = sweep.run(row["run"])
        cols["run"].append(run.index)
        if "case" in cols:
            cols["case"].append(run.case)
        cols["status"].append(row["status"])
        cols["message"].append(row["message"])
        for k in sweep.spec.grid:
            v = run.params[k]
            cols[k].append(v if schema.field(k).type != pa.string() else yaml_value(v))
        for k in sweep.spec.vary:
            cols[k].append(run.params[k])
        cols["seed"].append(run.seed)
        cols["t_end_s"].append(row["t_end"])
        for m in sweep.metrics:
            cols[m].append(row["metrics"].get(m, np.nan))
        cols["wall_s"].append(row["wall_s"])
        cols["host"].append(row.get("host", ""))
    return pa.table({k: pa.array(v, type=schema.field(k).type) for k, v in cols.items()}, schema=schema)


# -- the folder -------------------------------------------------------------------------------------
def check_out(out: str | Path, sweep: Sweep, field: str = "--out") -> bool:
    """``out`` can hold this sweep: a new or empty folder (returns False) or the folder of this same SPEC
    (returns True: a resume). Another sweep's folder, or a folder with other files, is refused."""
    p = check_output_dir(out, field)
    if not p.is_dir():
        return False
    entries = [e.name for e in p.iterdir() if e.name != LOCK]
    if not entries:
        return False
    m = p / MANIFEST
    if not m.is_file():
        raise ConfigError(field, str(out), f"a new or empty folder, or the folder of this same sweep (it holds "
                                           f"{', '.join(sorted(entries)[:3])}{' ...' if len(entries) > 3 else ''} "
                                           f"and no {MANIFEST})")
    try:
        manifest = json.loads(m.read_text(encoding="utf-8"))
        old = manifest["spec_hash"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError(field, str(out), f"a sweep folder with a readable {MANIFEST}") from None
    if old != sweep.spec_hash:
        raise ConfigError(field, str(out), f"a new folder, or the folder of this same SPEC (it holds sweep "
                                           f"{manifest.get('name', '?')!r} of another SPEC, base scenario, platform or URDF "
                                           "file, or aeroarm version: "
                                           f"hash {old[:12]}, this SPEC {sweep.spec_hash[:12]}; a changed SPEC "
                                           "needs a new --out)")
    return True


def read_chunks(out: Path, sweep: Sweep | None = None) -> pa.Table | None:
    """Every chunk's rows as one table (None without chunks); a run found twice is an error."""
    files = sorted((out / CHUNKS).glob("chunk_*.parquet")) if (out / CHUNKS).is_dir() else []
    if not files:
        return None
    tables = [pq.read_table(f) for f in files]
    if sweep is not None:
        schema = table_schema(sweep)
        for f, t in zip(files, tables):
            if not t.schema.equals(schema):
                raise ConfigError(str(f), "a chunk of other columns", "the columns of this SPEC's results")
    table = pa.concat_tables(tables)
    runs = table.column("run").to_numpy()
    if len(np.unique(runs)) != len(runs):
        raise SimulationError(f"{out}: a run recorded twice in {CHUNKS}/ (a sweep folder written by two processes?)")
    return table


class ChunkWriter:
    """Writes rows as ``chunks/chunk_NNNNNN.parquet``, each file whole (tmp + os.replace)."""

    def __init__(self, out: Path, sweep: Sweep):
        self.dir = out / CHUNKS
        self.dir.mkdir(parents=True, exist_ok=True)
        self.sweep = sweep
        have = [int(f.stem.split("_")[1]) for f in self.dir.glob("chunk_*.parquet")]
        self.next = max(have, default=-1) + 1
        for stale in self.dir.glob(".chunk_*"):  # a temporary file of a process killed while writing
            stale.unlink(missing_ok=True)

    def write(self, rows: list[dict]) -> None:
        if not rows:
            return
        buf = io.BytesIO()
        pq.write_table(rows_table(self.sweep, rows), buf)
        atomic_write_bytes(self.dir / f"chunk_{self.next:06d}.parquet", buf.getvalue())
        self.next += 1


def finalize(out: Path, sweep: Sweep) -> pa.Table:
    """``results.parquet`` from the chunks, sorted by run; every run exactly once, or an error."""
    table = read_chunks(out, sweep)
    n = sweep.n_runs
    runs = table.column("run").to_numpy() if table is not None else np.zeros(0, np.int64)
    if len(runs) != n or not np.array_equal(np.sort(runs), np.arange(n)):
        raise SimulationError(f"{out}: {len(runs)} of {n} runs recorded; the sweep is not finished")
    table = table.take(pa.array(np.argsort(runs, kind="stable")))
    buf = io.BytesIO()
    pq.write_table(table, buf)
    atomic_write_bytes(out / RESULTS, buf.getvalue())
    return table


# -- execution --------------------------------------------------------------------------------------
def _items(sweep: Sweep, runs: list[int]) -> list[tuple]:
    out = []
    for i in runs:
        r = sweep.run(i)
        out.append((i, r.scenario, r.overrides))
    return out


def _stop_if_interrupted(row: dict) -> None:
    """A run that ended because of Ctrl-C or SIGTERM is not a result: not recorded, the sweep stops."""
    if row["status"] == INTERRUPTED:
        raise KeyboardInterrupt(f"sweep interrupted ({row['message']})")


def execute_local(sweep: Sweep, todo: list[int], writer: ChunkWriter, *, workers: int, chunk_runs: int,
                  progress: SweepProgress | None = None) -> None:
    """The runs ``todo`` in ``workers`` threads of this process; a chunk written every ``chunk_runs`` rows
    and at the end (also when stopped: the rows of finished runs are kept)."""
    host = socket.gethostname()
    buffer: list[dict] = []

    def on_row(row: dict) -> None:
        _stop_if_interrupted(row)
        row["host"] = host
        buffer.append(row)
        if len(buffer) >= chunk_runs:
            writer.write(buffer)
            buffer.clear()
        if progress is not None:
            progress.update(1)

    try:
        run_rows(_items(sweep, todo), threads=workers, on_row=on_row, invalid_as_status=True)
    finally:
        writer.write(buffer)


def dask_chunk(items: list[tuple]) -> list[dict]:
    """One Dask task: a chunk of runs, one after the other on the worker's thread."""
    host = socket.gethostname()
    rows = run_rows(items, threads=1, invalid_as_status=True)
    for row in rows:
        row["host"] = host
    return rows


@contextlib.contextmanager
def dask_client(scheduler: str, workers: int):
    """A Dask client on ``scheduler``: ``local`` starts a LocalCluster on 127.0.0.1 with ``workers`` worker
    processes of one thread (closed at the end); else the address of a running scheduler
    (``tcp://host:port``). Opened before anything is written: a scheduler that does not answer is bad input."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ConfigError("--scheduler", scheduler, "an installed Dask (pip install 'aeroarm[cluster]')") from None
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(host="127.0.0.1", n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=10)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ConfigError("--scheduler", scheduler, f"local, or the address of a running Dask scheduler "
                                                            f"(tcp://host:port; {type(exc).__name__}: "
                                                            f"{str(exc)[:120]})") from None
        try:
            yield client
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


def execute_dask(sweep: Sweep, todo: list[int], writer: ChunkWriter, *, client, chunk_runs: int,
                 progress: SweepProgress | None = None) -> None:
    """Chunks of ``chunk_runs`` runs as Dask tasks (:func:`dask_chunk`) on ``client``'s cluster; each
    chunk's rows are written here, in this process, as its task finishes (a task retried after a lost
    worker gives its rows once: only the future's result is written)."""
    from dask.distributed import as_completed

    chunks = [todo[k:k + chunk_runs] for k in range(0, len(todo), chunk_runs)]
    futures = [client.submit(dask_chunk, _items(sweep, c), pure=False) for c in chunks]
    try:
        for fut in as_completed(futures):
            rows = fut.result()
            for row in rows:
                _stop_if_interrupted(row)
            writer.write(rows)
            if progress is not None:
                progress.update(len(rows))
    finally:
        for fut in futures:
            fut.cancel()


def run_sweep(spec_path: str | Path, out: str | Path, *, workers: int | None = None, scheduler: str | None = None,
              chunk_runs: int | None = None, progress=None, field: str = "--out") -> dict:
    """Check the SPEC and ``out``, then run every run that ``out`` does not hold yet; write ``results.parquet``.

    Returns ``{"sweep", "table", "resumed", "ran", "wall_s"}``. ``progress``: a stream for the progress
    line (:class:`~aeroarm.sweep.progress.SweepProgress`), or None.
    """
    sweep = load_sweep(spec_path)
    workers = max(1, int(workers or os.cpu_count() or 1))
    if chunk_runs is not None and (not isinstance(chunk_runs, int) or chunk_runs < 1):
        raise ConfigError("--chunk-runs", chunk_runs, "a positive number of runs per chunk file")
    chunk_runs = chunk_runs or max(4, 4 * workers)
    resumed = check_out(out, sweep, field)
    p = Path(out)
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(dask_client(scheduler, workers)) if scheduler is not None else None
        p.mkdir(parents=True, exist_ok=True)
        stack.enter_context(FolderLock(p / LOCK, field, str(out), "a sweep folder no other process is writing"))
        if not resumed:  # the manifest first: a folder with it is this sweep's, whatever follows
            atomic_write_text(p / MANIFEST, json.dumps({
                "name": sweep.spec.name, "spec_hash": sweep.spec_hash, "spec": str(Path(spec_path).resolve()),
                "runs": sweep.n_runs, "columns": table_schema(sweep).names, "aeroarm_version": __version__},
                indent=2) + "\n")
        if not resumed or not (p / SPEC_COPY).is_file():
            atomic_write_text(p / SPEC_COPY, sweep.text)
        have = read_chunks(p, sweep)
        done = set(have.column("run").to_pylist()) if have is not None else set()
        todo = [i for i in range(sweep.n_runs) if i not in done]
        writer = ChunkWriter(p, sweep)
        line = SweepProgress(sweep.n_runs, len(done), progress) if progress is not None else None
        try:
            if todo and scheduler is None:
                execute_local(sweep, todo, writer, workers=workers, chunk_runs=chunk_runs, progress=line)
            elif todo:
                execute_dask(sweep, todo, writer, client=client, chunk_runs=chunk_runs, progress=line)
        finally:
            if line is not None:
                line.close()
        table = finalize(p, sweep)
    return {"sweep": sweep, "table": table, "resumed": resumed, "ran": len(todo),
            "wall_s": time.perf_counter() - t0}


def status_counts(table: pa.Table) -> dict[str, int]:
    values, counts = np.unique(np.asarray(table.column("status").to_pylist(), dtype=object), return_counts=True)
    return {str(v): int(c) for v, c in zip(values, counts)}


__all__ = ["MACHINE_COLUMNS", "RESULTS", "check_out", "finalize", "rows_table", "run_sweep", "status_counts",
           "table_schema", "INVALID"]
