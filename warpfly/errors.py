"""User-facing errors: every one names the field and the value, and the CLI prints it without a traceback."""


class WarpflyError(Exception):
    """Base class of errors caused by user input (scene files, species, command-line options)."""


class ConfigError(WarpflyError):
    """A scene file, species definition or option is invalid."""


class SimulationError(WarpflyError):
    """The simulation blew up (NaN or runaway speed) and was stopped before anything was rendered."""
