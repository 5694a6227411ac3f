"""Loading YAML into the typed schemas, with one-line errors (field, value, expected)."""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import Annotated, Any, TypeVar, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ConfigDict, Tag, ValidationError

from .errors import ConfigError, config_errors, short_repr

T = TypeVar("T", bound=BaseModel)


class Strict(BaseModel):
    """Base of every schema: unknown keys are refused, values are frozen, NaN/inf refused."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True)


#: Bounds on what one YAML file may hold. An alias (``*name``) stands for the whole value of its
#: anchor (``&name``), so nine lines of aliases of aliases ("billion laughs") stand for 9^9 values
#: that validation, error messages and the resolved-scenario writer would each expand. Values are
#: counted as expanded (a scalar, list or mapping is one; a mapping's keys count too); a long
#: open-loop script belongs in a CSV file (``controller.open_loop.csv``).
YAML_MAX_VALUES = 1_000_000
#: Nesting of lists and mappings (aliases expanded); the schemas need about 8 levels.
YAML_MAX_DEPTH = 64
#: Digits of an integer (a float overflows at 309; Python refuses to read more than 4300).
YAML_MAX_INT_DIGITS = 1000


class _UniqueKeyLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
    """A YAML loader that refuses a key given twice in one mapping (on libyaml's parser when PyYAML
    has it: several times faster on the resolved scenarios that every run and report reads), and
    turns a scalar that its tag cannot read (``2001-99-99``, ``!!float abc``) into a ConfigError."""

    def construct_object(self, node, deep=False):
        if node.tag == "tag:yaml.org,2002:int" and len(str(node.value)) > YAML_MAX_INT_DIGITS:
            raise ConfigError(f"line {node.start_mark.line + 1}", f"an integer of {len(node.value)} characters",
                              f"a number of at most {YAML_MAX_INT_DIGITS} digits")
        try:
            return super().construct_object(node, deep=deep)
        except ConfigError:
            raise
        except (ValueError, TypeError, OverflowError) as exc:
            kind = str(node.tag).rsplit(":", 1)[-1]
            raise ConfigError(f"line {node.start_mark.line + 1}", node.value if isinstance(node, yaml.ScalarNode)
                              else kind, f"a valid YAML {kind} ({str(exc)[:80]})") from None


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            hash(key)
        except TypeError:
            raise ConfigError(f"line {key_node.start_mark.line + 1}", f"a {type(key).__name__} as a key",
                              "a plain key (a name)") from None
        if key in seen:
            raise ConfigError(f"line {key_node.start_mark.line + 1}: {key}", "a second value", "each key once")
        seen[key] = loader.construct_object(value_node, deep=deep)
    return seen


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


class _Refused(Exception):
    """A composed YAML node over one of the bounds; ``path`` is filled in on the way out."""

    def __init__(self, node, value: str, expected: str):
        self.node, self.value, self.expected, self.path = node, value, expected, []


def _check_bounds(root, unit: str = "one file") -> None:
    """Refuse a composed document whose values, aliases expanded, exceed :data:`YAML_MAX_VALUES` or
    nest deeper than :data:`YAML_MAX_DEPTH`, or that holds an alias inside its own anchor (a value
    that contains itself). Each node is measured once (shared nodes are memoised), so the check
    costs the size of the file, not of its expansion. ``unit`` names what is bounded in the message."""
    measured: dict[int, tuple[int, int]] = {}  # id(node) -> (values, height) of its expansion
    open_nodes: set[int] = set()

    def walk(node, depth: int) -> tuple[int, int]:
        key = id(node)
        if key in open_nodes:
            raise _Refused(node, "an alias inside the value of its own anchor",
                           "aliases (*name) of values that do not contain them")
        if depth > YAML_MAX_DEPTH:
            raise _Refused(node, f"values nested more than {YAML_MAX_DEPTH} levels deep",
                           f"at most {YAML_MAX_DEPTH} levels of lists and mappings")
        if key not in measured:
            open_nodes.add(key)
            values, height = 1, 0
            if isinstance(node, yaml.SequenceNode):
                children = enumerate(node.value)
            elif isinstance(node, yaml.MappingNode):
                children = ((k.value if type(k) is yaml.ScalarNode else "?", c)
                            for pair in node.value for k, c in ((pair[0], pair[0]), (pair[0], pair[1])))
            else:
                children = ()
            for label, child in children:
                if type(child) is yaml.ScalarNode:  # most nodes: counted here, without a call
                    values += 1
                    height = height or 1
                    continue
                try:
                    n, h = walk(child, depth + 1)
                except _Refused as exc:
                    exc.path.append(label)
                    raise
                values += n
                height = max(height, h + 1)
                if values > YAML_MAX_VALUES:
                    break
            open_nodes.discard(key)
            measured[key] = (values, height)
        values, height = measured[key]
        if depth + height > YAML_MAX_DEPTH:
            raise _Refused(node, f"values nested more than {YAML_MAX_DEPTH} levels deep (aliases expanded)",
                           f"at most {YAML_MAX_DEPTH} levels of lists and mappings")
        if values > YAML_MAX_VALUES:
            raise _Refused(node, f"more than {YAML_MAX_VALUES} values once its aliases (*name) are expanded",
                           f"at most {YAML_MAX_VALUES} values in {unit} (a long open-loop script: "
                           "controller.open_loop.csv)")
        return values, height

    walk(root, 0)


def read_yaml(path: str | os.PathLike) -> Any:
    """Parse a YAML file; a missing, unparsable or oversized file (:data:`YAML_MAX_VALUES`,
    :data:`YAML_MAX_DEPTH`, aliases expanded) is a :class:`ConfigError` naming the file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "no such file", "an existing YAML file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(p), type(exc).__name__, "a readable UTF-8 text file") from None
    return parse_yaml_text(text, p.name)


def parse_yaml_text(text: str, source: str) -> Any:
    """The YAML document ``text`` (already read from the file called ``source``), loaded as
    :func:`read_yaml` loads a file: the same bounds (:data:`YAML_MAX_VALUES`, :data:`YAML_MAX_DEPTH`,
    aliases expanded; :data:`YAML_MAX_INT_DIGITS`), each key once. What breaks them, or text that is
    not YAML, is a :class:`ConfigError` whose field starts with ``source``."""
    try:
        return _load_bounded(text)
    except _Refused as exc:
        where = _loc(tuple(reversed(exc.path))) if exc.path else "(top level)"
        raise ConfigError(f"{source}: {where} (line {exc.node.start_mark.line + 1})", exc.value,
                          exc.expected) from None
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc.field}", exc.value, exc.expected) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{source}{where}", problem, "valid YAML") from None


def _load_bounded(text: str, unit: str = "one file") -> Any:
    """The one document of ``text``, composed, checked against the bounds (:func:`_check_bounds`) and
    only then constructed. Raises :class:`_Refused` (a bound), :class:`ConfigError` (a key given twice,
    a scalar its tag cannot read; field ``line N``) or :class:`yaml.YAMLError` (not YAML)."""
    loader = _UniqueKeyLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_bounds(node, unit)
        return loader.construct_document(node)
    finally:
        loader.dispose()


#: First characters of a value written as YAML structure or syntax (a flow list or mapping, an anchor,
#: an alias, a tag, a quoted or block scalar): such a value that does not parse is refused, not read as text.
_YAML_SYNTAX_START = tuple("[{&*!|>\"'")


def parse_yaml_value(text: str, field: str, shown: str) -> Any:
    """A YAML value given on the command line (``--set KEY=VALUE``), loaded as :func:`read_yaml` loads
    a file: the same bounds (:data:`YAML_MAX_VALUES`, :data:`YAML_MAX_DEPTH`, aliases expanded; an alias
    inside its own anchor), each key once, integers of at most :data:`YAML_MAX_INT_DIGITS` digits. What
    breaks them is a :class:`ConfigError` naming ``field`` and the option as written (``shown``).

    Text that is not YAML is the string itself (``--set description=a: b: c``), unless it is written
    as YAML structure (starts with ``[``, ``{``, an anchor, alias, tag or quote): that is refused."""
    try:
        return _load_bounded(text, f"one {field} value")
    except _Refused as exc:
        raise ConfigError(field, shown, f"{exc.expected} (it has {exc.value})") from None
    except ConfigError as exc:  # a key given twice, a scalar its tag cannot read (field "line N[: key]")
        key = exc.field.split(": ", 1)[1] if ": " in exc.field else ""
        got = exc.value if isinstance(exc.value, str) else short_repr(exc.value)
        raise ConfigError(field, shown, f"{exc.expected} (it has {got}{f' for {key}' if key else ''})") from None
    except yaml.YAMLError as exc:
        if not text.lstrip().startswith(_YAML_SYNTAX_START):
            return text
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(field, shown, f"a valid YAML value ({problem})") from None


def _loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def validate(model: type[T], data: Any, *, prefix: str = "") -> T:
    """Validate ``data`` against ``model``; every problem becomes a one-line ConfigError, raised
    together (:class:`~aeroarm.errors.ConfigErrors`) when there are several: one line per field.

    A value that no member of a union accepts is reported as the first member saw it (as pydantic
    orders them), not once per member.
    """
    if data is None:
        data = {}
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        errors: list[ConfigError] = []
        chosen: dict[tuple, str] = {}  # union location -> the member whose errors are reported
        for err in exc.errors():
            loc, parent, members = _clean_loc(model, tuple(err.get("loc", ())))
            if any(chosen.get(where, member) != member for where, member in members):
                continue  # another member of the same union has been reported already
            for where, member in members:
                chosen.setdefault(where, member)
            errors.append(_one_error(err, loc, parent, prefix))
        raise config_errors(errors) from None


def _one_error(err: dict, loc: tuple, parent: Any, prefix: str) -> ConfigError:
    """One pydantic error as a ConfigError: the field as the file writes it, the value, what was expected."""
    field = ".".join(x for x in [prefix, _loc(loc)] if x)
    kind = err.get("type", "")
    msg = err.get("msg", "")
    if kind == "extra_forbidden":
        allowed = sorted(getattr(parent, "model_fields", {}) or {})
        expected = "one of the known keys" + (f" ({', '.join(allowed)})" if allowed else "")
        return ConfigError(field, "an unknown key", expected)
    if kind == "missing":
        return ConfigError(field, "nothing", "a value (this key is required)")
    value = err.get("input")
    expected = msg
    for lead in ("Value error, ", "Assertion failed, ", "Input should be "):
        if expected.startswith(lead):
            expected = expected[len(lead) :]
    if kind == "finite_number" or (isinstance(value, float) and not math.isfinite(value)):
        expected = "a finite number"
    if kind in ("union_tag_invalid", "union_tag_not_found") and isinstance(value, dict):
        tag = value.get("type")
        value = tag if tag is not None else value
        tags = _tags(err)
        expected = f"a known type ({tags})" if tags else expected
        field = field + (".type" if tag is not None else "")
    return ConfigError(field, value, expected)


def _tags(err: dict) -> str:
    ctx = err.get("ctx") or {}
    return str(ctx.get("expected_tags", "")).replace("'", "")


def _strip(ann: Any) -> Any:
    while get_origin(ann) is Annotated:
        ann = get_args(ann)[0]
    return ann


def _member_tag(member: Any) -> set:
    tags = set()
    if get_origin(member) is Annotated:
        for meta in get_args(member)[1:]:
            if isinstance(meta, Tag):
                tags.add(meta.tag)
    base = _strip(member)
    fields = getattr(base, "model_fields", None)
    if fields and "type" in fields:
        tags.update(a for a in get_args(fields["type"].annotation) if isinstance(a, str))
    return tags


def tagged_member_keys(model: Any, data: Any, path: list[str], tag: Any) -> set[str] | None:
    """The keys of the member ``tag`` of the tagged union (a ``type`` key) found at ``path`` of ``data``
    validated as ``model`` (``reference`` of a scenario: the keys of ``hold``); ``None`` when there is
    no such union there or no such member. Unions on the way are resolved by the data's own ``type``."""
    ann: Any = model
    node = data
    for part in [*path, None]:
        ann = _strip(ann)
        if get_origin(ann) is Union:
            members = get_args(ann)
            kind = node.get("type") if isinstance(node, dict) and part is not None else tag
            match = [m for m in members if kind in _member_tag(m)]
            if part is None:
                keys = getattr(_strip(match[0]), "model_fields", None) if match else None
                return set(keys) if keys is not None else None
            real = [_strip(m) for m in (match or members) if m is not type(None)]
            ann = next((m for m in real if isinstance(node, dict) == (get_origin(m) is not list)), Any)
            ann = _strip(ann)
        if part is None:
            return None
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            f = ann.model_fields.get(part)
            ann = f.annotation if f is not None else Any
        elif get_origin(ann) in (list, tuple):
            ann = get_args(ann)[0] if get_args(ann) else Any
        elif get_origin(ann) is dict:
            ann = get_args(ann)[1] if get_args(ann) else Any
        else:
            return None
        try:
            node = node[int(part)] if isinstance(node, list) else node[part]
        except (KeyError, IndexError, ValueError, TypeError):
            node = None
    return None


def _clean_loc(model: Any, loc: tuple) -> tuple[tuple, Any, list]:
    """Drop pydantic's union member labels from an error location; also return the model that holds
    the last key (for the list of known keys) and, for each union on the way, ``(its location,
    the member label)`` (so that the errors of one member only are reported)."""
    out: list = []
    members_seen: list = []
    ann: Any = model
    parent: Any = model
    for i, part in enumerate(loc):
        ann = _strip(ann)
        origin = get_origin(ann)
        if origin is Union:
            members = get_args(ann)
            match = [m for m in members if part in _member_tag(m)]
            if isinstance(part, str) and match:
                ann = match[0]
                continue
            if isinstance(part, str) and _is_member_label(part, members):
                members_seen.append((loc[:i], part))
                labelled = [m for m in members if getattr(_strip(m), "__name__", None) == part]
                ann = labelled[0] if labelled else Any
                if ann is Any and ("[" in part or part in _SIMPLE_LABELS):
                    sub = [m for m in (_strip(x) for x in members) if get_origin(m) in (list, tuple, dict)]
                    ann = next((m for m in sub if str(get_origin(m).__name__) == part.split("[")[0]), Any)
                continue
            models = [m for m in (_strip(x) for x in members) if isinstance(m, type) and issubclass(m, BaseModel)]
            lists = [m for m in (_strip(x) for x in members) if get_origin(m) in (list, tuple)]
            if isinstance(part, int) and lists:
                ann = lists[0]
                origin = get_origin(ann)
            elif models:
                ann = models[0]
        ann = _strip(ann)
        origin = get_origin(ann)
        if origin in (list, tuple) and isinstance(part, int):
            out.append(part)
            ann = get_args(ann)[0] if get_args(ann) else Any
            continue
        if origin is dict:
            out.append(part)
            ann = get_args(ann)[1] if get_args(ann) else Any
            continue
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            parent = ann
            out.append(part)
            f = ann.model_fields.get(part) if isinstance(part, str) else None
            ann = f.annotation if f is not None else Any
            continue
        if isinstance(part, str) and ("[" in part or part.startswith("function-")):
            continue
        out.append(part)
    return tuple(out), parent, members_seen


#: pydantic's labels of the plain members of a union in an error location (``platform.str``).
_SIMPLE_LABELS = ("str", "int", "float", "bool", "bytes", "none")


def _is_member_label(part: str, members: tuple) -> bool:
    """``part`` of an error location names a member of a union (not a key): a label such as
    ``str``, ``list[float]``, ``literal['hover','zero']``, or a member model's class name. A union
    with one member besides None (``Optional[X]``) has no labels."""
    real = [m for m in members if m is not type(None)]
    if len(real) < 2:
        return False
    names = {getattr(_strip(m), "__name__", None) for m in real}
    return (part in names or part in _SIMPLE_LABELS or "[" in part
            or part.startswith(("function-", "constrained-")))


def _writable_dir(d: Path) -> bool:
    """``d`` accepts new entries: the process may write there, and the folder is not marked read-only
    (no write bit at all; root may write anyway, but the owner's intent is honoured)."""
    return os.access(d, os.W_OK | os.X_OK) and bool(d.stat().st_mode & 0o222)


def _check_location(p: Path, field: str, shown: str) -> None:
    """The nearest existing folder above ``p`` is a folder one may write in (so ``p`` can be created)."""
    up = p.parent
    while not up.exists() and up != up.parent:
        up = up.parent
    if not up.is_dir():
        raise ConfigError(field, shown, f"a path whose folders can be created ({up} is a file)")
    if not _writable_dir(up):
        raise ConfigError(field, shown, f"a path in a writable folder ({up} is read-only)")


def check_output_dir(path: str | os.PathLike, field: str = "out") -> Path:
    """Refuse, before any work, an output folder that cannot be written: an existing file, a path under
    a file, a read-only folder (or one under a read-only folder). Returns the path; creates nothing."""
    p = Path(os.path.abspath(path))
    shown = str(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(field, shown, "a folder to write into (an existing file is in the way)")
    _check_location(p, field, shown)
    if p.is_dir() and not _writable_dir(p):
        raise ConfigError(field, shown, "a writable folder (it is read-only)")
    return p


def check_output_file(path: str | os.PathLike, field: str = "out") -> Path:
    """Refuse, before any work, an output file that cannot be written: an existing folder, a path under
    a file, or one in a read-only folder. Returns the path; creates nothing."""
    p = Path(os.path.abspath(path))
    shown = str(path)
    if p.is_dir():
        raise ConfigError(field, shown, "a file name (an existing folder is in the way)")
    _check_location(p, field, shown)
    return p


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))
