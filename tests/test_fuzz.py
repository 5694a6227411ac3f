"""Property-based test of the command line on generated platform and scenario files.

Documents are generated from the pydantic schemas themselves (:class:`PlatformSpec`,
:class:`ScenarioSpec`, the controllers' gain schemas): every field path of a schema, with a value
that its annotation allows (numbers within their bounds, literals, lists of the right length,
nested models, union members), applied to a flyable base (a preset platform, a controller pair,
0.02 s of simulated time). Then mutated: wrong types, out-of-range numbers, NaN, inf, huge and
tiny values, empty lists, unknown keys, removed keys. ``aeroarm check`` and ``aeroarm run`` run
in-process (:func:`aeroarm.cli.main`) and every outcome must be one of:

* exit 0: a completed run whose ``summary.json`` is strict JSON without a non-finite metric and
  whose log holds finite states (no silent NaN); ``check`` prints no ``nan``;
* exit 1: a run that ended early, its ``summary.json`` giving a status other than ``completed``;
* exit 2: one line on stderr (``aeroarm: error: ...``), no traceback, no run folder left.

Never exit 3 (an internal error), a traceback, or a hang (a watchdog ends an example after
:data:`WATCHDOG_S`). ``make test`` runs :data:`FAST_EXAMPLES` derandomised examples (the same
ones every time, about 30 s); the ``slow`` test runs more, freshly random.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import re
import signal
import tempfile
import warnings
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import annotated_types as at
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from aeroarm.cli import main
from aeroarm.controllers import registry
from aeroarm.models.platform import PRESET_DIR
from aeroarm.models.schema import PlatformSpec
from aeroarm.scenarios.schema import ScenarioSpec
from aeroarm.simulation.result import COMPLETED, STATUSES, SimResult

from ._helpers import set_at as _set

FAST_EXAMPLES = 120
SLOW_EXAMPLES = 1500
WATCHDOG_S = 120  # an example that takes longer hangs (one takes 0.1-0.5 s; the machine may be loaded)
DURATION = 0.02  # s of simulated time: 20 steps at the default dt
PRESETS = {name: yaml.safe_load((PRESET_DIR / f).read_text())
           for name, f in (("octo", "octo_s1000.yaml"), ("hexa", "hexa_tilted.yaml"))}
UAV_GAINS = [schema for _, schema in registry._uav_entries().values()]
ARM_GAINS = [schema for _, schema in registry._arm_entries().values()]
NUMBER_RANGE = 100.0  # the magnitude of a valid generated number (extremes are the mutations' job)


# -- values that a schema annotation allows -----------------------------------------------------------
def _unwrap(ann: Any) -> tuple[Any, list]:
    """The bare type of an annotation and its constraints (Gt, Ge, Lt, Le, MinLen, MaxLen, ...)."""
    meta: list = []
    while get_origin(ann) is Annotated:
        ann, *extra = get_args(ann)
        meta += extra
    flat: list = []
    for m in meta:
        flat += m.metadata if isinstance(m, FieldInfo) else [m]
    return ann, flat


def _bound(meta: list, kind: type, attr: str):
    return next((getattr(m, attr) for m in meta if isinstance(m, kind)), None)


def _float_strategy(meta: list) -> st.SearchStrategy:
    gt, ge, lt, le = (_bound(meta, k, a) for k, a in ((at.Gt, "gt"), (at.Ge, "ge"), (at.Lt, "lt"), (at.Le, "le")))
    lo = gt if gt is not None else ge if ge is not None else -NUMBER_RANGE
    hi = lt if lt is not None else le if le is not None else NUMBER_RANGE
    hi = min(hi, lo + 2 * NUMBER_RANGE)
    return st.floats(min_value=lo, max_value=hi, exclude_min=gt is not None, exclude_max=lt is not None,
                     allow_nan=False, allow_infinity=False)


def value_of(ann: Any, depth: int = 0) -> st.SearchStrategy:
    """A strategy of values that ``ann`` (a field annotation of a schema) accepts, typewise and within
    its numeric and length bounds (cross-field rules, e.g. thrust_min < thrust_max, may still fail)."""
    ann, meta = _unwrap(ann)
    origin = get_origin(ann)
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return model_doc(ann, depth + 1)
    if origin is Union:
        return st.one_of([value_of(a, depth) for a in get_args(ann)])
    if origin is Literal:
        return st.sampled_from(get_args(ann))
    if origin in (list, tuple):
        args = get_args(ann)
        if origin is tuple and args and args[-1] is not Ellipsis:
            return st.tuples(*[value_of(a, depth + 1) for a in args]).map(list)
        lo, hi = _bound(meta, at.MinLen, "min_length") or 0, _bound(meta, at.MaxLen, "max_length")
        return st.lists(value_of(args[0] if args else float, depth + 1), min_size=lo,
                        max_size=hi if hi is not None else max(lo, 4 if depth < 4 else 1))
    if origin is dict:
        return st.dictionaries(st.sampled_from(["k", "gain", "x"]), st.floats(-10, 10), max_size=2)
    if ann is bool:
        return st.booleans()
    if ann is int:
        lo, hi = _bound(meta, at.Ge, "ge"), _bound(meta, at.Le, "le")
        lo = 0 if lo is None else lo
        return st.integers(min_value=lo, max_value=min(hi if hi is not None else lo + 30, lo + 30))
    if ann is float:
        return _float_strategy(meta)
    if ann is str:
        return st.text(alphabet="abcxyz_-.", min_size=0, max_size=8)
    if ann is type(None):
        return st.none()
    if ann is Any:
        return st.one_of(st.floats(-10, 10), st.text(max_size=4))
    raise TypeError(f"no strategy for {ann!r}")


def model_doc(model: type[BaseModel], depth: int = 0) -> st.SearchStrategy:
    """A mapping for ``model``: every required field, and any subset of the others."""
    req = {k: value_of(f.annotation if not f.metadata else _annotate(f), depth) for k, f in
           model.model_fields.items() if f.is_required()}
    opt = {k: value_of(f.annotation if not f.metadata else _annotate(f), depth) for k, f in
           model.model_fields.items() if not f.is_required()}
    return st.fixed_dictionaries(req, optional=opt if depth < 5 else {})


def _annotate(f: FieldInfo):
    return Annotated[(f.annotation, *f.metadata)]


def field_paths(model: type[BaseModel], prefix: tuple = (), depth: int = 0) -> list[tuple[tuple, Any]]:
    """Every (path, annotation) of a schema, through nested models, lists of models and unions;
    ``"*"`` in a path stands for a list index."""
    out = []
    for name, f in model.model_fields.items():
        ann = _annotate(f) if f.metadata else f.annotation
        path = prefix + (name,)
        out.append((path, ann))
        if depth < 6:
            for sub, sub_prefix in _models_in(ann, path):
                out += field_paths(sub, sub_prefix, depth + 1)
    return out


def _models_in(ann: Any, path: tuple) -> list[tuple[type[BaseModel], tuple]]:
    ann, _ = _unwrap(ann)
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [(ann, path)]
    if get_origin(ann) is Union:
        return [m for a in get_args(ann) for m in _models_in(a, path)]
    if get_origin(ann) is list and get_args(ann):
        return _models_in(get_args(ann)[0], path + ("*",))
    return []


SCENARIO_PATHS = [p for p in field_paths(ScenarioSpec)
                  if p[0][0] not in ("platform", "aeroarm_version") and p[0] not in (("sim", "duration"),)]
PLATFORM_PATHS = field_paths(PlatformSpec)
assert len(SCENARIO_PATHS) > 100 and len(PLATFORM_PATHS) > 50  # the walk reaches the nested models


# -- mutations -------------------------------------------------------------------------------------
BAD_VALUES = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-300, 0, -1, 0.0, -0.0, 10 ** 30, "",
                     "nan", "x", [], [1.0], [math.nan] * 3, [[]], {}, {"zz": 1}, None, True, False, [0.0] * 40]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10 ** 20), max_value=10 ** 20),
    st.text(max_size=6),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=5),
)


def _nodes(doc: Any, path: tuple = ()) -> list[tuple]:
    """The paths of every node in a document (mappings by key, lists by index)."""
    out = [path]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _nodes(v, path + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _nodes(v, path + (i,))
    return out


def _get(doc: Any, path: tuple) -> Any:
    for k in path:
        doc = doc[k]
    return doc


def _put(doc: dict, path: tuple, value: Any, draw) -> None:
    """Set ``path`` (``"*"``: an index of the list there, or a new item) to ``value``, making the
    mappings and lists on the way."""
    node = doc
    for i, k in enumerate(path[:-1]):
        nxt = path[i + 1]
        if k == "*":
            if not isinstance(node, list):
                return
            if not node or draw(st.booleans()):
                node.append({} if nxt != "*" else [])
            k = draw(st.integers(0, len(node) - 1))
        elif not isinstance(node, dict):
            return
        elif not isinstance(node.get(k), (dict, list)):
            node[k] = [] if nxt == "*" else {}
        node = node[k]
    last = path[-1]
    if last == "*":
        if isinstance(node, list):
            if node and draw(st.booleans()):
                node[draw(st.integers(0, len(node) - 1))] = value
            else:
                node.append(value)
    elif isinstance(node, dict):
        node[last] = value


@st.composite
def edited(draw, base: dict, paths: list, n_max: int) -> dict:
    """``base`` with up to ``n_max`` schema-valid edits (a path of the schema set to a value its
    annotation allows), then up to two mutations of any node (a bad value, an unknown key, a
    removed key)."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(0, n_max))):
        path, ann = draw(st.sampled_from(paths))
        _put(doc, path, draw(value_of(ann)), draw)
    for _ in range(draw(st.integers(0, 2))):
        path = draw(st.sampled_from(_nodes(doc)))
        kind = draw(st.sampled_from(["value", "value", "unknown_key", "remove"]))
        if kind == "value" and path:
            _get(doc, path[:-1])[path[-1]] = draw(BAD_VALUES)
        elif kind == "unknown_key" and isinstance(_get(doc, path), dict):
            _get(doc, path)["zz_" + draw(st.text(alphabet="abc", max_size=3))] = draw(BAD_VALUES)
        elif kind == "remove" and path and isinstance(_get(doc, path[:-1]), dict):
            del _get(doc, path[:-1])[path[-1]]
    return doc


@st.composite
def cases(draw, n_max: int = 3) -> tuple[dict, dict, bool]:
    """(platform, scenario, inline): the platform inlined in the scenario or in its own file."""
    platform = draw(edited(PRESETS[draw(st.sampled_from(sorted(PRESETS)))], PLATFORM_PATHS, n_max))
    uav = draw(st.sampled_from(registry.UAV_CONTROLLERS))
    arm = draw(st.sampled_from(registry.ARM_CONTROLLERS))
    base = {"name": "fuzz", "sim": {"duration": DURATION, "plant": draw(st.sampled_from(["coupled", "decoupled"]))},
            "controller": {"uav": uav, "arm": arm}}
    if draw(st.booleans()):
        base["reference"] = draw(value_of(ScenarioSpec.model_fields["reference"].annotation))
    if draw(st.booleans()):  # gains drawn from the gain schema of a controller (the chosen one or not)
        which = draw(st.sampled_from(["uav_gains", "arm_gains"]))
        schema = draw(st.sampled_from(UAV_GAINS if which == "uav_gains" else ARM_GAINS))
        base["controller"][which] = draw(value_of(schema))
    scenario = draw(edited(base, SCENARIO_PATHS, n_max))
    return platform, scenario, draw(st.booleans())


# -- running and judging ---------------------------------------------------------------------------
class Hang(BaseException):
    """Raised by the watchdog (a BaseException: the CLI's own handlers must not turn it into an exit code)."""


@contextlib.contextmanager
def watchdog(seconds: int):
    def fire(signum, frame):
        raise Hang(f"no outcome after {seconds} s")

    previous = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def cli(argv: list[str]) -> tuple[int, str, str, list]:
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err), watchdog(WATCHDOG_S):
        warnings.simplefilter("always")
        code = main(argv)
    return code, out.getvalue(), err.getvalue(), [str(w.message) for w in caught]


def _strict_json(text: str) -> dict:
    def refuse(token):
        raise AssertionError(f"summary.json holds {token}: not strict JSON")

    return json.loads(text, parse_constant=refuse)


def judge_bad_input(code: int, err: str, warned: list, what: str) -> None:
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    # One line per bad field (a file's errors are all reported at once), each a clean error line.
    assert lines and len(lines) <= 51 and all(ln.startswith("aeroarm: error: ") or ln.startswith("... and ")
                                         for ln in lines), (what, err)
    assert not warned, (what, warned)  # the CLI would print each warning: a line that is not an error


def judge_run(code: int, out: str, err: str, warned: list, folder: Path) -> None:
    assert code in (0, 1, 2), (code, err)
    if code == 2:
        judge_bad_input(code, err, warned, "run")
        assert not folder.exists(), sorted(p.name for p in folder.iterdir())
        return
    assert "Traceback" not in err, err
    summary = _strict_json((folder / "summary.json").read_text())
    assert summary["status"] in STATUSES and (summary["status"] == COMPLETED) == (code == 0), (code, summary)
    if code == 1:
        assert summary["message"], summary
        return
    for name, value in summary["metrics"].items():  # null only with its reason, never from a NaN
        if value is None:
            assert name in summary["metrics_null_reasons"], (name, summary)
            assert "not finite" not in summary["metrics_null_reasons"][name], (name, summary)
    if summary["samples"]:
        log = SimResult.load_parquet(folder / "log.parquet").columns
        states = [c for c in log if re.fullmatch(r"(p|v|w|quat)_\w|q_\d+|qd_\d+", c)]
        bad = [c for c in states if not np.all(np.isfinite(log[c]))]
        assert states and not bad, f"a completed run logs NaN or inf in {bad}"


def run_case(platform: dict, scenario: dict, inline: bool) -> None:
    with tempfile.TemporaryDirectory(prefix="aeroarm-fuzz-") as tmp:
        d = Path(tmp)
        (d / "platform.yaml").write_text(yaml.safe_dump(platform, sort_keys=False))
        scenario = dict(scenario, platform=platform if inline else "platform.yaml")
        (d / "scenario.yaml").write_text(yaml.safe_dump(scenario, sort_keys=False))
        code, out, err, warned = cli(["check", str(d / "platform.yaml")])
        assert code in (0, 2), (code, err)
        if code == 2:
            judge_bad_input(code, err, warned, "check")
        else:
            assert not re.search(r"\bnan\b", out, re.IGNORECASE), out
        code, out, err, warned = cli(["run", str(d / "scenario.yaml"), "--out", str(d / "run")])
        judge_run(code, out, err, warned, d / "run")


FAST = settings(max_examples=FAST_EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large], print_blob=True)
SLOW = settings(FAST, max_examples=SLOW_EXAMPLES, derandomize=False)


@FAST
@given(cases())
def test_generated_files_end_cleanly(case):
    run_case(*case)


@pytest.mark.slow
@SLOW
@given(cases(n_max=6))
def test_generated_files_end_cleanly_many(case):
    run_case(*case)


def test_the_generator_reaches_every_outcome():
    # The examples are not all refused at the first key: the same generator gives completed runs,
    # refused files and refused platforms (checked on a fixed sample, so that this cannot drift).
    codes = {"run": set(), "check": set()}
    seen: list = []

    @settings(FAST, max_examples=40)
    @given(cases())
    def collect(case):
        seen.append(case)

    collect()
    for platform, scenario, inline in seen:
        with tempfile.TemporaryDirectory(prefix="aeroarm-fuzz-") as tmp:
            d = Path(tmp)
            (d / "platform.yaml").write_text(yaml.safe_dump(platform, sort_keys=False))
            (d / "scenario.yaml").write_text(yaml.safe_dump(dict(scenario, platform=platform), sort_keys=False))
            codes["check"].add(cli(["check", str(d / "platform.yaml")])[0])
            codes["run"].add(cli(["run", str(d / "scenario.yaml"), "--out", str(d / "run")])[0])
    assert {0, 2} <= codes["run"] and {0, 2} <= codes["check"], codes


def _nothing(d):
    return None


# What the generator found, each now a clean exit 2 (before: an internal error, a numpy warning on
# stderr, or a completed run with a NaN reference).
@pytest.mark.parametrize("platform_edit,scenario_edit,uav,needles", [
    (_set(["g"], 5e-324), _nothing, "pid", ["g: got 5e-324", "greater than or equal to 0.1"]),  # ZeroDivisionError
    (_set(["uav", "mass"], 1e-300), _nothing, "ndobc", ["uav.mass: got 1e-300", "a UAV mass of at least 0.001 kg (1 g)"]),
    (_set(["uav", "inertia"], [0.36, 0.36, 1e308]), _nothing, "ndobc", ["uav.inertia", "triangle inequality"]),  # warning
    (_nothing, _set(["sim", "log_rate"], 1e-320), "ndobc", ["log_rate", "gives inf"]),  # ZeroDivisionError
    (_nothing, _set(["sim", "dt"], 5e-324), "ndobc", ["sim:", "gives inf"]),  # OverflowError
    (_nothing, _set(["controller", "open_loop"], {"script": []}), "open_loop",
     ["controller.open_loop.script: got []", "at least 1 item"]),  # IndexError
    (_nothing, _set(["reference"], {"type": "helix", "period": 2.2e-313}), "open_loop",
     ["reference.period: got 2.2e-313", "at least 0.002 s"]),  # completed with NaN references
    (_nothing, _set(["reference"], {"type": "helix", "arm_amplitude": [1, 1, 1], "arm_period": [10, 1e-300, 3]}),
     "open_loop", ["reference.arm_period[1]: got 1e-300"]),
    (_nothing, _set(["reference"], {"type": "quintic", "end": [1, 0, 0], "duration": 1e-300}), "open_loop",
     ["reference.duration: got 1e-300", "at least 0.001 s"]),
])
def test_what_the_generator_found_is_a_clean_error(platform_edit, scenario_edit, uav, needles):
    platform = copy.deepcopy(PRESETS["octo"])
    platform_edit(platform)
    scenario = {"name": "found", "sim": {"duration": DURATION}, "controller": {"uav": uav, "arm": "open_loop"}}
    scenario_edit(scenario)
    with tempfile.TemporaryDirectory(prefix="aeroarm-fuzz-") as tmp:
        d = Path(tmp)
        (d / "scenario.yaml").write_text(yaml.safe_dump(dict(scenario, platform=platform), sort_keys=False))
        code, out, err, warned = cli(["run", str(d / "scenario.yaml"), "--out", str(d / "run")])
        judge_run(code, out, err, warned, d / "run")
        assert code == 2, (code, err)
        for n in needles:
            assert n in err, (n, err)
