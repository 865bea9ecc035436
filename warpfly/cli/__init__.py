"""The ``warpfly`` command line: the group and its error handling; the commands live by kind in :mod:`.runs`
(simulate, render, export: fly a scene and write an output), :mod:`.science` (experiment, tune: the paper's
experiments and the parameter search) and :mod:`.tools` (scenes, bench, sweep)."""

from __future__ import annotations

import sys

import click

from ..errors import WarpflyError


class _Group(click.Group):
    """Prints user errors (bad scene, bad option, blow-up, a failed write) as one clear line, never a traceback,
    and exits with the error's code (warpfly.errors); a signal (Ctrl-C, SIGTERM, SIGHUP) exits with 128 + its
    number once every temporary file is gone."""

    def invoke(self, ctx):
        from .. import signals

        previous = signals.install()
        try:
            return super().invoke(ctx)
        except WarpflyError as err:
            click.echo(f"warpfly: error: {'; '.join(str(err).splitlines())}", err=True)
            sys.exit(err.exit_code)
        except click.UsageError as err:  # a bad option value or name: one line too, with where to look
            hint = f" ({err.ctx.command_path} -h for help)" if err.ctx is not None else ""
            click.echo(f"warpfly: error: {err.format_message()}{hint}", err=True)
            sys.exit(err.exit_code)
        except OSError as err:  # the environment failed us (a read or write the code did not expect to fail)
            where = f": {err.filename}" if err.filename else ""
            click.echo(f"warpfly: error: {err.strerror or err}{where}", err=True)
            sys.exit(1)
        except KeyboardInterrupt as err:
            signum = signals.number(err)
            click.echo(f"warpfly: interrupted ({signals.name(signum)}); no output was written", err=True)
            sys.exit(128 + signum)
        except Exception:
            # a Terminated raised inside a C call comes back wrapped (PyOpenGL's ctypes callbacks turn it into
            # ctypes.ArgumentError "argument 2: Terminated: 15"): still the signal, not a failure of warpfly
            signum = signals.received()
            if not signum:
                raise
            click.echo(f"warpfly: interrupted ({signals.name(signum)}); no output was written", err=True)
            sys.exit(128 + signum)
        finally:
            from ..io import sweep

            sweep()  # a temporary file whose owner never learned its name (a signal right after it was made)
            signals.restore(previous)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="warpfly")
def main():
    """warpfly: butterfly swarms by the flight model of Anzai et al. (IPSJ 2000), on NVIDIA Warp."""
    # (Warp's start-up messages are held back by warpfly.runtime, when a command first needs Warp:
    # WARPFLY_VERBOSE=1 lets them through)


# the commands register themselves on main
from . import runs, science, tools  # noqa: E402,F401
from ..options import finite_floats  # noqa: E402

finite_floats(main)  # NaN and inf refused by every float option, those of science.py and later ones too


class _Choice(click.Choice):
    """click's Choice, refusing in words: "'tabel1' is not one of table1, claims, species or course (did you mean
    'table1'?)" (click's says "'tabel1' is not one of 'table1', 'claims', ...")."""

    def convert(self, value, param, ctx):
        try:
            return super().convert(value, param, ctx)
        except click.BadParameter:
            from ..species import did_you_mean

            names = [str(c) for c in self.choices]
            listed = ", ".join(names[:-1]) + f" or {names[-1]}" if len(names) > 1 else names[0]
            self.fail(f"{value!r} is not one of {listed}{did_you_mean(str(value), names, quote=True)}", param, ctx)


def readable_choices(group: click.Group) -> None:
    """Every Choice option and argument of ``group``'s commands refuses in words (:class:`_Choice`), and an
    argument of choices is named by its metavar (``EXPERIMENT``), not as click's '{table1|claims|...}'."""
    for command in group.commands.values():
        if isinstance(command, click.Group):
            readable_choices(command)
        for param in command.params:
            if type(param.type) is click.Choice:
                param.type = _Choice(param.type.choices, case_sensitive=param.type.case_sensitive)
                if isinstance(param, click.Argument) and param.metavar is None:
                    param.metavar = param.name.upper()


readable_choices(main)
