"""Exception types the CLI turns into one-line messages (no traceback, non-zero exit).

Every error raised for bad *input* (files, scenarios, configurations, models) derives from
:class:`AoaVsError`; anything else escaping to the CLI is a bug and keeps its traceback.
"""


class AoaVsError(Exception):
    """Base class: a problem with the user's input, reported as one line."""

    exit_code = 2


class DataError(AoaVsError):
    """A flight log or dataset violates the Parquet contract (missing, corrupt, NaN, columns)."""


class ConfigError(AoaVsError):
    """A scenario, fit configuration or mapping file is invalid (names the key)."""


class TrimError(AoaVsError):
    """JSBSim could not trim the aircraft for the requested condition."""


class ModelError(AoaVsError):
    """A model file is invalid, of another schema version, or does not fit the data."""


class SimulationDivergedError(ModelError):
    """Free-run simulation of a model left any physical bound (unstable model)."""


def one_line(exc: BaseException) -> str:
    """A library exception's message folded onto one line (for an ``AoaVsError`` message)."""
    return " ".join(str(exc).split()) or type(exc).__name__
