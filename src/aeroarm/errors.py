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


class SimulationError(AeroarmError, RuntimeError):
    """A run could not be carried out (not a divergence: those end with a status)."""


class Interrupted(KeyboardInterrupt):
    """A stop asked by a signal (the CLI raises it from its SIGINT and SIGTERM handlers); a run that
    gets it ends with status ``interrupted`` and keeps its log, as on Ctrl-C."""

    def __init__(self, signum: int, name: str):
        self.signum = signum
        super().__init__(f"interrupted by {name}")
