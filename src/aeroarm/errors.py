"""Errors raised by aeroarm.

Every error about input names the field, the value it got and what was expected, so that the CLI
can print it on one line and exit with status 2.
"""

from __future__ import annotations

#: Longest value shown in a message (characters), and longest field name and expectation.
SHOWN_MAX = 120
FIELD_MAX = 200
EXPECTED_MAX = 600


class _Full(Exception):
    pass


def short_repr(value: object, limit: int = SHOWN_MAX) -> str:
    """``repr(value)``, cut to ``limit`` characters (``...`` at the end), built only as far as the cut:
    the work is bounded by ``limit``, not by the size of ``value`` (a list of 10^9 items, a value
    that contains itself, an integer of 10^5 digits). Lists, tuples, dicts, sets and pydantic models
    are walked; strings and bytes are cut before ``repr``; other objects use their own ``repr``."""
    out: list[str] = []
    room = [limit + 1]
    active: set[int] = set()

    def put(text: str) -> None:
        out.append(text[: room[0]])
        room[0] -= len(text)
        if room[0] <= 0:
            raise _Full

    def items_of(v: object, t: type):
        """(opening, closing, (label, item) pairs, lazily) of a container; label a key or 'name='."""
        if t is dict:
            return "{", "}", iter(v.items())
        if t in (list, tuple):
            opening, closing = ("[", "]") if t is list else ("(", ",)" if len(v) == 1 else ")")
            return opening, closing, ((None, x) for x in v)
        if t in (set, frozenset):
            opening, closing = ("{", "}") if t is set else ("frozenset({", "})")
            return opening, closing, ((None, x) for x in v)
        return f"{t.__name__}(", ")", ((f"{k}=" if k is not None else "", x) for k, x in v.__repr_args__())

    def walk(v: object) -> None:
        t = type(v)
        if t in (str, bytes):
            put(repr(v[: limit + 1]) if len(v) > limit else repr(v))
        elif t is int and v.bit_length() > 3 * limit:
            put(f"<an integer of about {int(v.bit_length() * 0.30103)} digits>")
        elif t in (set, frozenset) and not v:
            put(f"{t.__name__}()")
        elif t in (list, tuple, set, frozenset, dict) or (not isinstance(v, type) and hasattr(v, "__pydantic_fields__")):
            if id(v) in active:  # a value that contains itself, shown as repr shows it
                put("[...]" if t is list else "{...}" if t is dict else "(...)")
                return
            active.add(id(v))
            opening, closing, items = items_of(v, t)
            put(opening)
            for i, (label, x) in enumerate(items):
                if i:
                    put(", ")
                if t is dict:
                    walk(label)
                    put(": ")
                elif label:
                    put(label)
                walk(x)
            put(closing)
            active.discard(id(v))
        else:
            try:
                put(repr(v))
            except _Full:
                raise
            except Exception:  # a repr that fails (an integer subclass of 10^5 digits, a broken object)
                put(f"<{t.__name__}>")

    try:
        walk(value)
    except _Full:
        pass
    shown = "".join(out)
    return shown if len(shown) <= limit else shown[: limit - 3] + "..."


def _cut(text: str, limit: int) -> str:
    """``text`` cut in its middle to ``limit`` characters (its start and its end stay readable)."""
    if len(text) <= limit:
        return text
    head = (limit - 3) * 2 // 3
    return text[:head] + "..." + text[len(text) - (limit - 3 - head):]



class AeroarmError(Exception):
    """Base class of every aeroarm error."""


class ConfigError(AeroarmError, ValueError):
    """Bad input: a platform, scenario, CSV or URDF that cannot be used.

    Parameters
    ----------
    field : str
        Dotted path of the offending field (``"uav.mass"``) or a file name.
    value : object
        The value that was given.
    expected : str
        What was expected, in words.
    """

    def __init__(self, field: str, value: object, expected: str):
        self.field = field
        self.value = value
        self.expected = expected
        # every part bounded, and the value's repr never built whole (it may stand for 10^9 items)
        super().__init__(f"{_cut(str(field), FIELD_MAX)}: got {short_repr(value)}, "
                         f"expected {_cut(str(expected), EXPECTED_MAX)}")


class ConfigErrors(ConfigError):
    """Every problem found in one input at once (each bad field of a file), one :class:`ConfigError`
    a line; its own field, value and expected are the first one's. At most :attr:`SHOWN` lines are
    shown, then how many more there are."""

    SHOWN = 50

    def __init__(self, errors: list[ConfigError]):
        self.errors = list(errors)
        first = self.errors[0]
        super().__init__(first.field, first.value, first.expected)

    def __str__(self) -> str:
        lines = [str(e) for e in self.errors[: self.SHOWN]]
        if len(self.errors) > self.SHOWN:
            lines.append(f"... and {len(self.errors) - self.SHOWN} more problems in the same input")
        return "\n".join(lines)


def config_errors(errors: list[ConfigError]) -> ConfigError:
    """One error for a list of them: the error itself for one, a :class:`ConfigErrors` for several
    (nested ones flattened, each field once: the first problem named for it)."""
    flat: list[ConfigError] = []
    seen: set[str] = set()
    for e in errors:
        for one in getattr(e, "errors", [e]):
            if one.field not in seen:
                seen.add(one.field)
                flat.append(one)
    return flat[0] if len(flat) == 1 else ConfigErrors(flat)


def renamed(exc: ConfigError, rename) -> ConfigError:
    """``exc`` (one error or several) with each field ``f`` renamed ``rename(f)``, value and expected kept."""
    return config_errors([ConfigError(rename(e.field), e.value, e.expected) for e in getattr(exc, "errors", [exc])])


class AeroarmWarning(UserWarning):
    """Something done that the user may not expect, said rather than done silently (the CLI prints it
    on stderr as ``aeroarm: warning: ...``)."""


class SimulationError(AeroarmError, RuntimeError):
    """A run could not be carried out (not a divergence: those end with a status)."""


class Interrupted(KeyboardInterrupt):
    """A stop asked by a signal (the CLI raises it from its SIGINT and SIGTERM handlers); a run that
    gets it ends with status ``interrupted`` and keeps its log, as on Ctrl-C."""

    def __init__(self, signum: int, name: str):
        self.signum = signum
        super().__init__(f"interrupted by {name}")
