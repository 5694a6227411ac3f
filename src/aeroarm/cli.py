"""Command line: ``aeroarm run | check | model export | scenarios | reproduce | report | sweep | schema |
scenario init | gains show``. Thin: parse, call, print.

Exit codes (README, "Command line"): 0 done; 1 a run ended early with a status (diverged, tilt limit,
...); 2 bad input, one line naming the field, the value and what was expected; 3 an internal error
(a bug: one line naming the exception and where; the traceback in a file, and on stderr with
``AEROARM_DEBUG=1``); 130 / 143 stopped by Ctrl-C / SIGTERM (a run keeps its log, status
``interrupted``); 141 stdout closed by its reader.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import tempfile
import threading
import traceback
import warnings
from pathlib import Path

import numpy as np

from . import __version__
from .config import check_output_dir, check_output_file
from .errors import AeroarmError, AeroarmWarning, ConfigError, Interrupted, renamed

EXIT_ENDED_EARLY = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
DEBUG_ENV = "AEROARM_DEBUG"
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE  # 141, as for a program that SIGPIPE ends
EXIT_INTERRUPTED = 128 + signal.SIGINT  # 130, as shells report Ctrl-C; SIGTERM gives 143

_SIGNALS_SEEN: list[int] = []


def _stop(signum, frame) -> None:
    """SIGINT and SIGTERM: raise :class:`~aeroarm.errors.Interrupted`, which a run turns into the status
    ``interrupted`` (its log and summary are written) and any other command into exit 128 + signal."""
    _SIGNALS_SEEN.append(signum)
    raise Interrupted(signum, signal.Signals(signum).name)


def _cmd_run(args) -> int:
    from .scenarios.build import run_to_dir
    from .simulation.progress import is_terminal
    from .simulation.result import INTERRUPTED

    check_output_dir(args.out, "--out")
    show = args.progress if args.progress is not None else is_terminal(sys.stderr)  # never on stdout
    res, summary = run_to_dir(args.scenario, args.out, args.set or [], out_field="--out", force=args.force,
                              progress=sys.stderr if show else None)
    out = Path(args.out)
    print(f"{summary['scenario']}: {res.status} ({res.message})")
    print(f"  plant {summary['plant']}, {summary['samples']} samples, wall {summary['wall_time_s']:.2f} s, "
          f"real-time factor {summary['real_time_factor']}")
    m, why = summary["metrics"], summary.get("metrics_null_reasons", {})
    if m["position_error_mean_m"] is None or m["tilt_max_deg"] is None:
        print(f"  metrics not computed: {why.get('position_error_mean_m') or why.get('tilt_max_deg')}")
    else:
        print(f"  position error mean {m['position_error_mean_m']:.4f} m, max {m['position_error_max_m']:.4f} m; "
              f"max tilt {m['tilt_max_deg']:.2f} deg")
    print(f"  wrote {out / 'log.parquet'}, {out / 'scenario.yaml'}, {out / 'summary.json'}")
    if res.status == INTERRUPTED:
        return 128 + _SIGNALS_SEEN[-1] if _SIGNALS_SEEN else EXIT_INTERRUPTED
    return 0 if res.status == "completed" else EXIT_ENDED_EARLY


def _cmd_check(args) -> int:
    from .models.platform import Platform
    from .models.report import platform_summary
    from .scenarios.build import platform_or_scenario

    kind, path = platform_or_scenario(args.file, "file")
    if kind == "scenario":
        return _check_scenario(path)
    p = Platform.from_file(path)  # refuses a layout that cannot hover
    try:
        p.require_controllable()  # and one that no UAV feedback controller can hold
    except ConfigError as exc:
        raise renamed(exc, lambda f: f"{Path(p.source).name}: {f}") from None
    print(platform_summary(p))
    return 0


def _cmd_export(args) -> int:
    from .models.platform import Platform
    from .models.urdf_export import export_urdf

    if args.format != "urdf":
        raise ConfigError("--format", args.format, "urdf")
    check_output_file(args.out, "--out")
    p = _platform_of(args.file)
    export_urdf(p, args.out)
    print(f"wrote {args.out}")
    return 0


def _check_scenario(path: Path) -> int:
    """``aeroarm check SCENARIO``: load and build the whole scenario (its platform, controllers, gains,
    reference, disturbances), then print what it runs and its platform's summary."""
    from .models.report import platform_summary
    from .scenarios.build import load_and_build

    b = load_and_build(path)
    s = b.spec
    print(f"scenario {s.name}  ({path}): valid")
    print(f"  plant {s.sim.plant}, {s.sim.duration:g} s at dt {s.sim.dt:g} s, reference {s.reference.type}, "
          f"controller uav {s.controller.uav} + arm {s.controller.arm}, {len(s.disturbances)} disturbance(s)")
    print(platform_summary(b.platform))
    return 0


def _platform_of(source: str):
    """The platform of ``model export``'s argument: a preset, a platform file, or a scenario (file or
    library name), whose platform is loaded as a run would load it."""
    from .models.platform import Platform
    from .scenarios.build import load_platform, load_scenario, platform_or_scenario

    kind, path = platform_or_scenario(source, "file")
    if kind == "platform":
        return Platform.from_file(path)
    spec, base = load_scenario(path)
    try:
        return load_platform(spec, base)
    except ConfigError as exc:
        raise renamed(exc, lambda f: f"{path.name}: {f}") from None


def _cmd_presets(args) -> int:
    """``aeroarm presets list``: each preset's full name, short name and first comment line."""
    from .models.platform import preset_names, preset_path

    for full, short in preset_names().items():
        first = ""
        for line in preset_path(full).read_text(encoding="utf-8").splitlines():
            if line.startswith("#"):
                first = line.lstrip("# ").strip()
                break
        print(f"{full:14s} {short:6s} {first}")
    return 0


def _add_first_hour_parsers(sub) -> None:
    """``aeroarm presets list``."""
    pr = sub.add_parser("presets", help="the platform presets (names usable wherever a platform is named)")
    pr.add_argument("action", choices=["list"])
    pr.set_defaults(func=_cmd_presets)


def _cmd_scenarios(args) -> int:
    from .scenarios.build import LIBRARY_DIR, library_path

    if args.action == "list":
        for f in sorted(LIBRARY_DIR.glob("*.yaml")):
            first = ""
            for line in f.read_text(encoding="utf-8").splitlines():
                if line.startswith("description:"):
                    first = line.split(":", 1)[1].strip().strip('"')
                    break
            print(f"{f.stem:28s} {first}")
        return 0
    p = library_path(args.name or "")
    if p is None:
        from .models.platform import did_you_mean

        names = sorted(f.stem for f in LIBRARY_DIR.glob("*.yaml"))
        raise ConfigError("scenario", args.name, f"a library scenario ({', '.join(names)})"
                                                 f"{did_you_mean(args.name or '', names)}")
    print(p.read_text(encoding="utf-8"), end="")
    return 0


def _cmd_report(args) -> int:
    from .reporting.runs import main_report

    check_output_dir(args.out, "--out")
    path = main_report([Path(p) for p in args.runs], Path(args.out))
    print(f"wrote {path}")
    return 0


def _cmd_reproduce(args) -> int:
    from .reporting.page import check_figure_formats
    from .reproduce import main_reproduce

    check_figure_formats(args.formats, "--formats")  # (before anything is written)
    check_output_dir(args.out, "--out")
    return int(main_reproduce(args.out, args.plant, processes=args.processes, duration=args.duration,
                              formats=args.formats, mpc=args.mpc))


def _cmd_schema(args) -> int:
    """``aeroarm schema platform|scenario [--out FILE]``: the JSON Schema, printed or written."""
    import json

    from .config import atomic_write_text
    from .schemas import json_schema

    if args.out is not None:
        check_output_file(args.out, "--out")
    text = json.dumps(json_schema(args.kind), indent=2) + "\n"
    if args.out is None:
        sys.stdout.write(text)
        return 0
    atomic_write_text(args.out, text)
    print(f"wrote {args.out}")
    return 0


def _cmd_scenario_init(args) -> int:
    """``aeroarm scenario init [--platform P] [--out FILE]``: a commented scenario, printed or written to a
    new file (an existing one is refused, exit 2)."""
    from .scenarios.template import scenario_template, write_template

    if args.out is not None:
        check_output_file(args.out, "--out")
        if os.path.lexists(args.out):
            raise ConfigError("--out", args.out, "a new file (it exists; aeroarm scenario init never replaces one)")
    text = scenario_template(args.platform, args.out)
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        write_template(args.out, text)
    except FileExistsError:  # made between the check and the write
        raise ConfigError("--out", args.out, "a new file (it exists; aeroarm scenario init never replaces one)") from None
    print(f"wrote {args.out}")
    return 0


def _cmd_gains(args) -> int:
    """``aeroarm gains show CONTROLLER [--platform P]``: gain names, units, defaults, the rule, the values;
    exit 2 (after the tables) when the platform refuses a controller's default gains."""
    from .controllers.gains_info import show

    text, refused = show(args.controller, args.platform)
    sys.stdout.write(text)
    if refused:
        raise refused[0]
    return 0


def _cmd_sweep(args) -> int:
    """``aeroarm sweep SPEC --out DIR [--workers N] [--scheduler ADDRESS]`` or ``aeroarm sweep report DIR``."""
    from .simulation.progress import is_terminal

    if args.spec == "report" and not os.path.isfile("report"):
        from .sweep.report import sweep_report

        if args.dir is None:
            raise ConfigError("DIR", None, "a sweep folder: aeroarm sweep report DIR")
        if args.out is not None:
            check_output_dir(args.out, "--out")
        print(f"wrote {sweep_report(args.dir, args.out)}")
        return 0
    if args.dir is not None:
        raise ConfigError("sweep", args.dir, "one SPEC file, then --out DIR (aeroarm sweep SPEC --out DIR)")
    if args.out is None:
        raise ConfigError("--out", None, "the sweep's folder (aeroarm sweep SPEC --out DIR)")
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", args.workers, "a positive number of worker threads (or processes)")
    from .sweep.run import run_sweep, status_counts

    show = args.progress if args.progress is not None else is_terminal(sys.stderr)
    r = run_sweep(args.spec, args.out, workers=args.workers, scheduler=args.scheduler, chunk_runs=args.chunk_runs,
                  progress=sys.stderr if show else None)
    counts = status_counts(r["table"])
    how = f"resumed, {r['ran']} run(s) to go" if r["resumed"] else f"{r['ran']} run(s)"
    print(f"sweep {r['sweep'].spec.name}: {r['table'].num_rows} runs ({how}) in {r['wall_s']:.1f} s; "
          + ", ".join(f"{k} {v}" for k, v in counts.items()))
    print(f"  wrote {Path(args.out) / 'results.parquet'}")
    if args.report:
        from .sweep.report import sweep_report

        print(f"  wrote {sweep_report(args.out)}")
    return 0


def _add_sweep_parser(sub) -> None:
    sw = sub.add_parser("sweep", help="Monte Carlo / grid sweep of a scenario (SPEC.yaml); 'sweep report DIR': its page")
    sw.add_argument("spec", help="the sweep SPEC (YAML), or 'report' to write the page of a sweep folder")
    sw.add_argument("dir", nargs="?", default=None, help="with 'report': the sweep folder")
    sw.add_argument("--out", default=None, help="the sweep's folder (results.parquet, chunks/); with 'report': the "
                                                "page's folder (default DIR/report)")
    sw.add_argument("--workers", type=int, default=None, help="threads (local) or LocalCluster worker processes "
                                                              "(--scheduler local); default: the CPU count")
    sw.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run chunks as Dask tasks: 'local' (a LocalCluster on 127.0.0.1) or tcp://host:port")
    sw.add_argument("--chunk-runs", type=int, default=None, help="runs per chunk file / Dask task "
                                                                 "(default 4 x workers)")
    sw.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                    help="progress on stderr (runs done, runs/s, time left); default: on when stderr is a terminal")
    sw.add_argument("--report", action=argparse.BooleanOptionalAction, default=True,
                    help="write DIR/report/index.html at the end (default: yes)")
    sw.set_defaults(func=_cmd_sweep)


def _add_reference_commands(sub) -> None:
    """``schema``, ``scenario init`` and ``gains show``: what a new user reads and starts from."""
    sc = sub.add_parser("schema", help="print the JSON Schema of the platform or scenario file (for editors)")
    sc.add_argument("kind", choices=["platform", "scenario"])
    sc.add_argument("--out", default=None, help="write it to this file instead of printing it")
    sc.set_defaults(func=_cmd_schema)

    si = sub.add_parser("scenario", help="start a scenario file (the library: aeroarm scenarios)")
    si_sub = si.add_subparsers(dest="scenario_command", required=True)
    init = si_sub.add_parser("init", help="write a commented scenario that aeroarm run accepts as it is")
    init.add_argument("--platform", default="hexa", help="a preset (octo, hexa) or a platform file (default: hexa)")
    init.add_argument("--out", default=None, help="the new scenario file (default: print it)")
    init.set_defaults(func=_cmd_scenario_init)

    gn = sub.add_parser("gains", help="a controller's gains: names, units, defaults and the rule that makes them")
    gn_sub = gn.add_subparsers(dest="gains_command", required=True)
    gs = gn_sub.add_parser("show", help="the gains of one controller (asmc: the UAV's and the arm's)")
    gs.add_argument("controller", help="a controller name: ndobc, asmc, geometric, pid, ndob, computed_torque, "
                                       "pd_gravity, open_loop (uav.asmc or arm.asmc for one side)")
    gs.add_argument("--platform", default=None,
                    help="a preset or platform file: also print the values the controller derives for it")
    gs.set_defaults(func=_cmd_gains)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="aeroarm", description="Aerial manipulator modelling, simulation and control.")
    ap.add_argument("--version", action="version", version=f"aeroarm {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scenario and write log.parquet, scenario.yaml, summary.json")
    r.add_argument("scenario", help="scenario YAML file, or the name of a library scenario")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scenario key, e.g. --set sim.plant=decoupled (repeatable)")
    r.add_argument("--force", action="store_true",
                   help="run even when sim.duration / sim.dt exceeds 1e9 plant steps (refused otherwise)")
    r.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="a progress line on stderr (simulated time, real-time factor, ETA); default: on when "
                        "stderr is a terminal")
    _unset_option(r)
    r.set_defaults(func=_cmd_run)

    c = sub.add_parser("check", help="validate a platform or scenario file and print its summary")
    c.add_argument("file", help="platform or scenario YAML file, a preset name (aeroarm presets list) or a "
                                "library scenario (aeroarm scenarios list)")
    c.set_defaults(func=_cmd_check)

    m = sub.add_parser("model", help="platform model tools")
    msub = m.add_subparsers(dest="model_command", required=True)
    e = msub.add_parser("export", help="write the UAV and arm as one URDF")
    e.add_argument("file", help="platform or scenario YAML file, a preset or a library scenario")
    e.add_argument("--format", default="urdf", help="output format (default: urdf)")
    e.add_argument("--out", required=True, help="output file")
    e.set_defaults(func=_cmd_export)

    rr = sub.add_parser("reproduce", help="run the paper's scenarios and write its tables, figures and claims")
    rr.add_argument("--out", required=True, help="output folder (index.html, tables/, figures/, runs/)")
    rr.add_argument("--plant", choices=["decoupled", "coupled", "both"], default="both",
                    help="plant(s) to run (default: both)")
    rr.add_argument("--processes", type=int, default=None, help="worker processes (default: the CPU count)")
    rr.add_argument("--duration", type=float, default=None,
                    help="shorten every run to this many seconds (claim windows scale with it; default: 30 s)")
    rr.add_argument("--formats", default="png", help="figure files: png, or png,svg (default: png)")
    rr.add_argument("--mpc", action="store_true",
                    help="also run the model-predictive end-effector arm (ee_mpc, Python engine, about 40 s of CPU "
                         "more) in 'Beyond the paper'")
    rr.set_defaults(func=_cmd_reproduce)

    rp = sub.add_parser("report", help="one self-contained HTML page for a set of run folders")
    rp.add_argument("runs", nargs="+", help="run folders written by 'aeroarm run'")
    rp.add_argument("--out", required=True, help="output folder for index.html, figures and tables")
    rp.set_defaults(func=_cmd_report)

    s = sub.add_parser("scenarios", help="the scenario library")
    s.add_argument("action", choices=["list", "show"])
    s.add_argument("name", nargs="?")
    s.set_defaults(func=_cmd_scenarios)
    _add_first_hour_parsers(sub)
    _add_reference_commands(sub)
    _add_sweep_parser(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    np.set_printoptions(precision=4, suppress=True)
    previous = {}
    _SIGNALS_SEEN.clear()
    if threading.current_thread() is threading.main_thread():
        previous = {sig: signal.signal(sig, _stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with _warnings_to_stderr():
            return _main(args)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def _warnings_to_stderr():
    """Print each :class:`~aeroarm.errors.AeroarmWarning` as one line ``aeroarm: warning: ...``."""
    with warnings.catch_warnings():
        warnings.simplefilter("always", AeroarmWarning)
        shown = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, AeroarmWarning):
                print(f"aeroarm: warning: {message}", file=sys.stderr)
            else:
                shown(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        yield


def _unset_option(run_parser) -> None:
    """``aeroarm run --unset KEY`` (repeatable, in order with ``--set``): remove a key of the scenario."""
    from .scenarios.build import Unset

    class _AppendUnset(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            namespace.set = [*(getattr(namespace, "set", None) or []), Unset(values)]

    run_parser.add_argument("--unset", action=_AppendUnset, metavar="KEY",
                            help="remove a scenario key so that its default applies, e.g. --unset "
                                 "disturbances.2 (repeatable; applied in order with --set)")


def _main(args) -> int:
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return code
    except BrokenPipeError:  # stdout closed by its reader (``aeroarm check octo | head -1``): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so that the flush at exit does not fail again
        return EXIT_BROKEN_PIPE
    except ConfigError as exc:  # one line per problem (every bad field of a file at once)
        for line in str(exc).splitlines():
            print(f"aeroarm: error: {line}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except AeroarmError as exc:
        print(f"aeroarm: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as exc:
        print(f"aeroarm: {str(exc) or 'interrupted'}", file=sys.stderr)
        return 128 + exc.signum if isinstance(exc, Interrupted) else EXIT_INTERRUPTED
    except Exception as exc:  # a bug, not bad input: a short report, the traceback on request
        print(internal_error_report(exc), file=sys.stderr)
        return EXIT_INTERNAL


def internal_error_report(exc: BaseException) -> str:
    """One line for an unexpected exception: its type, message and place, where to report it; the
    traceback goes to a file (and to stderr with ``AEROARM_DEBUG=1``)."""
    tb = traceback.extract_tb(exc.__traceback__)
    ours = [f for f in tb if f"{os.sep}aeroarm{os.sep}" in f.filename] or tb
    where = ""
    if ours:
        f = ours[-1]
        name = f.filename.split(f"{os.sep}aeroarm{os.sep}")[-1]
        where = f" in aeroarm/{name}:{f.lineno} ({f.name})"
    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    msg = str(exc).splitlines()[0] if str(exc) else ""
    if len(msg) > 200:
        msg = msg[:197] + "..."
    saved = ""
    try:
        fd, path = tempfile.mkstemp(prefix="aeroarm-traceback-", suffix=".txt")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(f"aeroarm {__version__}\nargv: {sys.argv!r}\n\n{text}")
        saved = f"; traceback in {path}"
    except OSError:
        pass
    line = (f"aeroarm: internal error: {type(exc).__name__}{where}: {msg} (a bug in aeroarm, not in your "
            f"input: please report it to the aeroarm issue tracker with the command{saved}; "
            f"{DEBUG_ENV}=1 prints the traceback)")
    if os.environ.get(DEBUG_ENV, "") not in ("", "0"):
        return text + line
    return line


if __name__ == "__main__":
    sys.exit(main())
