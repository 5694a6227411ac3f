"""The SPEC of a sweep: its schema, its checks against the scenario, and the list of runs it stands for.

A SPEC names a base scenario (a library name or a file, relative to the SPEC's folder), fixed
overrides (``set``), distributions over numeric scenario fields (``vary``), sampled ``samples`` times
by a seeded design (``method``: Latin hypercube, scrambled Sobol or plain random), and a ``grid`` of
values crossed with the samples (optionally ``cases``: named base scenarios with overrides of their
own, crossed too). Every combination of case and grid point sees the same ``samples`` draws (common
random numbers: two controllers are compared on the same perturbations).

Run ``i`` is ``(case, grid point, sample)`` in that order of nesting (the sample varies fastest); its
scenario seed is drawn from ``SeedSequence(seed, spawn_key=(i,))``: the same for a run whatever the
worker count, the order of execution or a resume.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from dataclasses import field as dc_field
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
import yaml
from pydantic import Field, model_validator

from .. import __version__
from ..batch import _format
from ..config import Strict, read_yaml, validate
from ..errors import AeroarmWarning, ConfigError, renamed

Finite = Annotated[float, Field(allow_inf_nan=False)]
Pair = Annotated[list[Finite], Field(min_length=2, max_length=2)]

#: The distributions of ``vary`` (exactly one a key), each with its parameters.
DISTRIBUTIONS = ("uniform", "normal", "truncnormal", "lognormal", "loguniform", "choice")


class Distribution(Strict):
    """One distribution: ``{uniform: [low, high]}``, ``{normal: [mean, std]}``, ``{truncnormal: [mean, std,
    low, high]}``, ``{lognormal: [mu, sigma]}`` (of the logarithm), ``{loguniform: [low, high]}`` (low > 0) or
    ``{choice: [v1, v2, ...]}`` (equally likely)."""

    uniform: Optional[Pair] = None
    normal: Optional[Pair] = None
    truncnormal: Optional[Annotated[list[Finite], Field(min_length=4, max_length=4)]] = None
    lognormal: Optional[Pair] = None
    loguniform: Optional[Pair] = None
    choice: Optional[Annotated[list[Finite], Field(min_length=1)]] = None

    @model_validator(mode="after")
    def _one(self):
        given = [k for k in DISTRIBUTIONS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"exactly one distribution ({', '.join(DISTRIBUTIONS)}), got "
                             f"{', '.join(given) if given else 'none'}")
        kind = given[0]
        p = getattr(self, kind)
        if kind in ("uniform", "loguniform") and not p[0] < p[1]:
            raise ValueError(f"{kind}: [low, high] with low < high, got {p}")
        if kind == "loguniform" and not p[0] > 0:
            raise ValueError(f"loguniform: low > 0, got {p[0]}")
        if kind in ("normal", "lognormal", "truncnormal") and not p[1] > 0:
            raise ValueError(f"{kind}: a standard deviation > 0, got {p[1]}")
        if kind == "truncnormal" and not p[2] < p[3]:
            raise ValueError(f"truncnormal: [mean, std, low, high] with low < high, got {p}")
        return self

    @property
    def kind(self) -> str:
        return next(k for k in DISTRIBUTIONS if getattr(self, k) is not None)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The inverse CDF at ``u`` in (0, 1): the draws of a design on the unit cube."""
        from scipy import special, stats

        p = getattr(self, self.kind)
        if self.kind == "uniform":
            return p[0] + u * (p[1] - p[0])
        if self.kind == "normal":
            return p[0] + p[1] * special.ndtri(u)
        if self.kind == "truncnormal":
            a, b = (p[2] - p[0]) / p[1], (p[3] - p[0]) / p[1]
            return np.clip(stats.truncnorm.ppf(u, a, b, loc=p[0], scale=p[1]), p[2], p[3])
        if self.kind == "lognormal":
            return np.exp(p[0] + p[1] * special.ndtri(u))
        if self.kind == "loguniform":
            return np.exp(math.log(p[0]) + u * (math.log(p[1]) - math.log(p[0])))
        values = np.asarray(p, float)
        return values[np.minimum((u * len(values)).astype(np.int64), len(values) - 1)]


Scalar = Union[bool, int, float, str]


class Case(Strict):
    """A named configuration: its own base scenario and overrides, crossed with the grid and the samples."""

    name: Annotated[str, Field(min_length=1)]
    base: Optional[str] = None  # default: the SPEC's base
    set: dict[str, Any] = {}


class Criterion(Strict):
    """What the report answers: the fraction of runs with ``metric <= at_most``, against ``fraction``."""

    metric: str = "ee_error_max_m"
    at_most: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 0.02  # in the metric's unit (m)
    fraction: Annotated[float, Field(gt=0, lt=1)] = 0.95


class SweepSpec(Strict):
    """A sweep (see the module docstring)."""

    name: str = "sweep"
    description: str = ""
    base: Optional[str] = None  # a library scenario or a scenario file (relative to the SPEC's folder)
    samples: Annotated[int, Field(ge=1, le=10_000_000)] = 1  # draws of the design
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0
    method: Literal["latin_hypercube", "sobol", "random"] = "latin_hypercube"
    set: dict[str, Any] = {}  # fixed overrides, the dotted keys of `aeroarm run --set`
    vary: dict[str, Distribution] = {}
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = {}
    cases: list[Case] = []
    criterion: Criterion = Criterion()

    @model_validator(mode="after")
    def _base(self):
        if self.base is None and (not self.cases or any(c.base is None for c in self.cases)):
            raise ValueError("a base scenario (base: NAME or FILE), or a base in every case")
        names = [c.name for c in self.cases]
        if len(set(names)) != len(names):
            raise ValueError(f"cases with names of their own, got {names}")
        return self


#: Keys a sweep sets itself, refused in ``set``, ``vary`` and ``grid``.
RESERVED = {"seed": "each run's seed is drawn from the SPEC's seed and the run index (set the SPEC's seed)"}
#: Column names of the results table that a parameter may not take.
OWN_COLUMNS = ("run", "case", "status", "message", "seed", "t_end_s", "wall_s", "host")


#: The library sweeps (``aeroarm sweep NAME --out DIR``).
LIBRARY_DIR = Path(__file__).resolve().parent / "library"


def library_sweeps() -> list[str]:
    return sorted(f.stem for f in LIBRARY_DIR.glob("*.yaml"))


def normalize_key(key: str) -> str:
    """``disturbances[0].scale`` -> ``disturbances.0.scale`` (the ``--set`` form)."""
    return re.sub(r"\[(\d+)\]", r".\1", str(key)).strip()


def yaml_value(value: Any) -> str:
    """A value as ``--set`` reads it: numbers with all their digits, anything else as flow YAML."""
    if isinstance(value, (bool, int, float, np.integer, np.floating)):
        return _format(value)
    text = yaml.safe_dump(value, default_flow_style=True, width=10**9, sort_keys=False)
    if text.endswith("\n...\n"):
        text = text[: -len("\n...\n")]
    return text.strip()


@dataclass(frozen=True)
class Run:
    index: int
    case: str
    scenario: str  # a library name or an absolute file path
    overrides: tuple[str, ...]
    params: dict  # column -> value (grid and vary keys as the SPEC writes them)
    seed: int


@dataclass
class Sweep:
    """A checked SPEC and everything derived from it."""

    spec: SweepSpec
    path: Path
    text: str  # the SPEC file as written
    bases: dict[str, str]  # case -> scenario (library name or absolute path)
    grid_points: list[dict]
    samples: np.ndarray  # (samples, len(vary)) draws, in the order of spec.vary
    spec_hash: str
    metrics: list[str]
    #: (case index, grid point index) -> the overrides every run of that configuration shares (case set,
    #: SPEC set, grid point), written once: a case's ``set`` of a whole disturbance list is a YAML dump of
    #: about a millisecond, which :meth:`run` would otherwise repeat for each of the thousands of runs.
    _fixed: dict = dc_field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def n_runs(self) -> int:
        return len(self.case_names) * len(self.grid_points) * self.spec.samples

    @property
    def case_names(self) -> list[str]:
        return list(self.bases)

    @property
    def param_columns(self) -> list[str]:
        return [*self.spec.grid, *self.spec.vary]

    def run(self, i: int) -> Run:
        s = self.spec
        n_s, n_g = s.samples, len(self.grid_points)
        c, rest = divmod(i, n_g * n_s)
        g, k = divmod(rest, n_s)
        case = self.case_names[c]
        params = dict(self.grid_points[g])
        ov = list(self.fixed_overrides(c, g))
        for j, key in enumerate(s.vary):
            v = float(self.samples[k, j])
            params[key] = v
            ov.append(f"{normalize_key(key)}={_format(v)}")
        seed = run_seed(s.seed, i)
        ov.append(f"seed={seed}")
        return Run(i, case, self.bases[case], tuple(ov), params, seed)

    def fixed_overrides(self, c: int, g: int) -> tuple[str, ...]:
        """The overrides of case ``c`` at grid point ``g``, shared by its runs: the case's ``set``, the
        SPEC's ``set``, the grid point's values (in that order; :meth:`run` adds the draws and the seed)."""
        key = (c, g)
        if key not in self._fixed:
            ov = [*self._case_set(self.case_names[c]),
                  *(f"{normalize_key(k)}={yaml_value(v)}" for k, v in self.spec.set.items()),
                  *(f"{normalize_key(k)}={yaml_value(v)}" for k, v in self.grid_points[g].items())]
            self._fixed[key] = tuple(ov)
        return self._fixed[key]

    def _case_set(self, case: str) -> list[str]:
        for c in self.spec.cases:
            if c.name == case:
                return [f"{normalize_key(k)}={yaml_value(v)}" for k, v in c.set.items()]
        return []


def run_seed(seed: int, index: int) -> int:
    """Run ``index``'s scenario seed, in [0, 2^63): from ``SeedSequence(seed, spawn_key=(index,))``."""
    word = np.random.SeedSequence(int(seed), spawn_key=(int(index),)).generate_state(1, dtype=np.uint64)[0]
    return int(word >> np.uint64(1))


def design(spec: SweepSpec) -> np.ndarray:
    """The ``(samples, len(vary))`` draws: a seeded design on the unit cube through each inverse CDF."""
    from scipy.stats import qmc

    d = len(spec.vary)
    n = spec.samples
    if d == 0:
        return np.zeros((n, 0))
    rng = np.random.default_rng(spec.seed)
    if spec.method == "latin_hypercube":
        u = _qmc(qmc.LatinHypercube, d, rng).random(n)
    elif spec.method == "sobol":
        import warnings

        if n & (n - 1):  # said once in aeroarm's words, SciPy's own warning silenced
            warnings.warn(AeroarmWarning(f"samples: {n} is not a power of 2: a Sobol design loses its balance "
                                         f"properties (e.g. samples: {1 << n.bit_length()})"), stacklevel=2)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            u = _qmc(qmc.Sobol, d, rng, scramble=True).random(n)
    else:
        u = rng.random((n, d))
    u = np.clip(u, 2.0 ** -53, 1.0 - 2.0 ** -53)  # (0, 1): an inverse CDF of an unbounded law stays finite
    return np.column_stack([dist.ppf(u[:, j]) for j, dist in enumerate(spec.vary.values())])


def _qmc(engine, d: int, rng, **kw):
    """A scipy.stats.qmc engine on ``rng`` (keyword ``rng`` from SciPy 1.15, ``seed`` before)."""
    try:
        return engine(d=d, rng=rng, **kw)
    except TypeError:
        return engine(d=d, seed=rng, **kw)


def _resolve_base(name: str, spec_dir: Path, field: str) -> str:
    from ..scenarios.build import library_names, library_path
    from ..models.platform import did_you_mean

    p = Path(name)
    p = p if p.is_absolute() else spec_dir / p
    if p.is_file():
        return str(p.resolve())
    if library_path(name) is not None:
        return name
    raise ConfigError(field, name, f"a library scenario ({', '.join(library_names())}) or a scenario file "
                                   f"(relative to the SPEC's folder; no such file){did_you_mean(name, library_names())}")


def _walk(data: Any, key: str):
    """The value at the dotted ``key`` of a resolved scenario, or raise KeyError with what was there."""
    node = data
    done: list[str] = []
    for part in key.split("."):
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            where = ".".join(done) or "the scenario"
            if isinstance(node, dict):
                has = f"{where} has {', '.join(map(str, node))}" if node else f"{where} is empty"
            elif isinstance(node, list):
                has = f"{where} has entries 0..{len(node) - 1}" if node else f"{where} is an empty list"
            else:
                has = f"{where} is {node!r:.40}"
            raise KeyError(has)
        done.append(part)
    return node


def _check_keys(spec: SweepSpec, resolved: dict, where: str) -> None:
    """Each ``vary`` key a numeric field of the scenario, each ``grid`` key a field of it."""
    for section, keys in (("vary", spec.vary), ("grid", spec.grid)):
        for key in keys:
            norm = normalize_key(key)
            field = f"{section}.{key}"
            if norm in RESERVED or key in OWN_COLUMNS:
                raise ConfigError(field, key, f"a scenario key other than {key} ({RESERVED.get(norm, 'a column of the results')})")
            if norm in ("base",) and section == "grid":
                raise ConfigError(field, key, "a scenario key (several base scenarios: cases, each with a base)")
            try:
                value = _walk(resolved, norm)
            except KeyError as exc:
                raise ConfigError(field, key, f"a dotted key that exists in the scenario{where} ({exc.args[0]})") from None
            if section == "vary" and (isinstance(value, bool) or not isinstance(value, (int, float))):
                kind = "a list" if isinstance(value, list) else "a mapping" if isinstance(value, dict) else \
                    "null" if value is None else f"{type(value).__name__} {value!r:.40}"
                hint = f"; vary each entry, e.g. {key}.0" if isinstance(value, list) else \
                    "; give it a number in set first" if value is None else ""
                raise ConfigError(field, key, f"a numeric scenario field (it is {kind}{where}{hint})")


def load_sweep(path: str | Path, field: str = "SPEC") -> Sweep:
    """Read and check a SPEC file: its schema, its base scenarios, its keys against each case's resolved
    scenario, every grid point and the extreme draws of each distribution built once. Bad input is a
    :class:`ConfigError` naming the SPEC's key (``vary.sim.plant``, ``grid.controller.uav``, ...)."""
    from ..scenarios.build import load_and_build, resolved_dict, summarize

    p = Path(path)
    if not p.is_file() and (LIBRARY_DIR / f"{path}.yaml").is_file():
        p = LIBRARY_DIR / f"{path}.yaml"
    if not p.is_file():
        names = ", ".join(library_sweeps())
        raise ConfigError(field, str(path), f"an existing sweep SPEC file (YAML) or a library sweep ({names})")
    data = read_yaml(p)
    if not isinstance(data, dict):
        raise ConfigError(p.name, type(data).__name__, "a mapping of sweep keys (base, samples, vary, ...)")
    try:
        spec = validate(SweepSpec, data)
    except ConfigError as exc:
        raise renamed(exc, lambda f: f"{p.name}: {f}") from None
    try:
        return _checked(spec, p, load_and_build, resolved_dict, summarize)
    except ConfigError as exc:
        raise renamed(exc, lambda f: f"{p.name}: {f}") from None


def _checked(spec: SweepSpec, p: Path, load_and_build, resolved_dict, summarize) -> Sweep:
    from ..simulation.rundir import partial_result

    spec_dir = p.resolve().parent
    for key in [*spec.set, *(k for c in spec.cases for k in c.set)]:
        if normalize_key(key) in RESERVED:
            raise ConfigError(f"set.{key}", spec.set.get(key), f"a scenario key other than seed ({RESERVED['seed']})")
    dup = set(map(normalize_key, spec.vary)) & set(map(normalize_key, spec.grid))
    if dup:
        raise ConfigError(f"grid.{sorted(dup)[0]}", sorted(dup)[0], "a key in vary or in grid, not both")
    if spec.cases:
        bases = {c.name: _resolve_base(c.base or spec.base, spec_dir, f"cases[{i}].base" if c.base else "base")
                 for i, c in enumerate(spec.cases)}
    else:
        bases = {"": _resolve_base(spec.base, spec_dir, "base")}
    keys = list(spec.grid)
    grid_points = [dict(zip(keys, combo)) for combo in itertools.product(*spec.grid.values())] or [{}]
    samples = design(spec)
    sweep = Sweep(spec, p, p.read_text(encoding="utf-8"), bases, grid_points, samples, "", [])
    inputs: dict[str, str] = {}  # "case/grid point" -> digest of the platform and files its scenario reads
    n_s, n_g = spec.samples, len(grid_points)
    metrics: list[str] = []
    for ci, case in enumerate(sweep.case_names):
        where = f" of case {case}" if case else ""
        first = sweep.run(ci * n_g * n_s)
        fixed = [o for o in first.overrides if not o.startswith("seed=")][: len(sweep._case_set(case)) + len(spec.set)]
        try:
            b = load_and_build(first.scenario, fixed)
        except ConfigError as exc:
            raise renamed(exc, lambda f: f"set{where}: {f}") from None
        _check_keys(spec, resolved_dict(b.spec, b.platform), where)
        if not metrics:
            m = summarize(partial_result([], np.zeros((0, 0)), {}), 0.0, b)["metrics"]
            metrics = [k for k, v in m.items() if not isinstance(v, list)]
        for g, point in enumerate(grid_points):  # every grid point builds (a controller that exists, ...)
            run = sweep.run((ci * n_g + g) * n_s)
            grid_ov = [f"{normalize_key(k)}={yaml_value(v)}" for k, v in point.items()]
            try:
                built = load_and_build(run.scenario, [*fixed, *grid_ov])
            except ConfigError as exc:
                raise _name_key(exc, spec.grid, "grid", point, where) from None
            inputs[f"{case}/{g}"] = read_inputs_digest(resolved_dict(built.spec, built.platform))
        for k, key in enumerate(spec.vary):  # the extreme draws of each distribution build
            for pick in (np.argmin, np.argmax):
                s = int(pick(samples[:, k]))
                run = sweep.run(ci * n_g * n_s + s)
                try:
                    load_and_build(run.scenario, [o for o in run.overrides if o.startswith(normalize_key(key) + "=")
                                                  or o in fixed])
                except ConfigError as exc:
                    raise ConfigError(f"vary.{key}", float(samples[s, k]),
                                      f"a distribution whose draws the scenario{where} accepts (draw {s}: "
                                      f"{exc.field}: {exc.expected})") from None
    sweep.metrics = metrics
    sweep.spec_hash = spec_hash(spec, bases, inputs)
    return sweep


def _name_key(exc: ConfigError, section: dict, name: str, point: dict, where: str) -> ConfigError:
    """A grid point the scenario refuses: the error on the SPEC's key when it is about that key."""
    for key in section:
        norm = normalize_key(key)
        fields = [e.field for e in getattr(exc, "errors", [exc])]
        if any(f == norm or f.endswith(f": {norm}") or f.startswith(norm + ".") for f in fields):
            e = next(e for e in getattr(exc, "errors", [exc]) if norm in e.field)
            return ConfigError(f"{name}.{key}", point[key], f"{e.expected}{where}")
    return ConfigError(f"{name} point {point}{where}: {exc.field}", exc.value, exc.expected)


def read_inputs_digest(resolved: dict) -> str:
    """SHA-256 of what a scenario reads besides its own file, from its resolved form
    (:func:`~aeroarm.scenarios.build.resolved_dict`): the platform as loaded (a preset or a platform file,
    inlined there), and the bytes of the files it names by path (the arm's URDF, the open-loop CSV)."""
    h = hashlib.sha256(json.dumps(resolved.get("platform"), sort_keys=True).encode())
    platform = resolved.get("platform") or {}
    named = [(platform.get("arm") or {}).get("urdf"), ((resolved.get("controller") or {}).get("open_loop") or {}).get("csv")]
    for path in named:
        if path:
            f = Path(path)
            h.update(str(path).encode() + b"\0" + (hashlib.sha256(f.read_bytes()).digest() if f.is_file() else b"-"))
    return h.hexdigest()


def spec_hash(spec: SweepSpec, bases: dict[str, str], inputs: dict[str, str] | None = None) -> str:
    """SHA-256 of what decides the results: the SPEC's values (not its comments), the text of each base
    scenario file, what each case and grid point reads besides (``inputs``: :func:`read_inputs_digest`,
    so that a changed platform file or URDF is a changed SPEC) and the aeroarm version."""
    h = hashlib.sha256()
    h.update(json.dumps(spec.model_dump(mode="json"), sort_keys=True).encode())
    for case, base in bases.items():
        text = Path(base).read_bytes() if Path(base).is_absolute() else base.encode()
        if not Path(base).is_absolute():
            from ..scenarios.build import library_path

            text = library_path(base).read_bytes()
        h.update(case.encode() + b"\0" + hashlib.sha256(text).digest())
    for key in sorted(inputs or {}):
        h.update(key.encode() + b"\0" + inputs[key].encode())
    h.update(__version__.encode())
    return h.hexdigest()
