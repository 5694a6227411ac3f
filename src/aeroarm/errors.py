"""Errors raised by aeroarm.

Every error about input names the field, the value it got and what was expected, so that the CLI
can print it on one line and exit with status 2.
"""

from __future__ import annotations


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
        shown = repr(value)
        if len(shown) > 120:
            shown = shown[:117] + "..."
        super().__init__(f"{field}: got {shown}, expected {expected}")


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
