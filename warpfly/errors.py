"""User-facing errors: every one names the field and the value, and the CLI prints it without a traceback.

The command line exits with the error's ``exit_code``: 2 for input it refuses (a scene, an option, a run that
cannot fit, a simulation that blew up), 1 for a run that failed writing its output (a full disk, an encoder
error), 128 + N for signal N (SIGINT 130, SIGTERM 143, SIGHUP 129).
"""


class WarpflyError(Exception):
    """Base class of errors caused by user input (scene files, species, command-line options)."""

    exit_code = 2


class ConfigError(WarpflyError):
    """A scene file, species definition or option is invalid."""


class SimulationError(WarpflyError):
    """The simulation blew up (NaN or runaway speed) and was stopped before anything was rendered."""


class OutputError(WarpflyError):
    """Writing an output failed (no space left, an encoder error, a folder that cannot be written); nothing was
    put in place of the output and any earlier file under its name is untouched."""

    exit_code = 1


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived (warpfly.signals): unwinds like Ctrl-C, so every temporary file is removed."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum
