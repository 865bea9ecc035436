"""Command-line options, checked as options: a bad value is blamed on the option that gave it (``--width =
-320: ...``), never on the scene file it overrides; numbers must be finite."""

from __future__ import annotations

import math
from typing import Annotated

import click
from pydantic import ConfigDict, TypeAdapter, ValidationError

from .errors import ConfigError
from .limits import NUMBER_MAX, SEED_MAX  # noqa: F401 (SEED_MAX re-exported: the CLI takes it from here)


class FiniteFloat(click.ParamType):
    """A finite float (click's FLOAT and FloatRange take 'nan' and 'inf'), optionally within [min, max]
    (``min_open``: > min, ``max_open``: < max). Every float option of the CLI is one (:func:`finite_floats`)."""

    name = "float"

    def __init__(self, min: float | None = None, max: float | None = None, min_open: bool = False,
                 max_open: bool = False):
        self.min, self.max, self.min_open, self.max_open = min, max, min_open, max_open

    def convert(self, value, param, ctx):
        if isinstance(value, float) and math.isfinite(value):
            x = value
        else:
            try:
                x = float(value)
            except (TypeError, ValueError):
                self.fail(f"{value!r} is not a number", param, ctx)
        if not math.isfinite(x):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        if self.min is not None and (x < self.min or (self.min_open and x == self.min)):
            self.fail(f"{value!r} must be {'above' if self.min_open else 'at least'} {self.min:g}", param, ctx)
        if self.max is not None and (x > self.max or (self.max_open and x == self.max)):
            self.fail(f"{value!r} must be {'below' if self.max_open else 'at most'} {self.max:g}", param, ctx)
        return x


def finite_floats(group: click.Group) -> None:
    """Makes every float option of every command of ``group`` (click.FLOAT or a FloatRange, also those a later
    change adds) a :class:`FiniteFloat` with the same bounds: NaN and infinities are refused as bad values."""
    for command in group.commands.values():
        if isinstance(command, click.Group):
            finite_floats(command)
        for param in command.params:
            t = param.type
            if isinstance(t, click.FloatRange):
                if t.clamp:
                    raise TypeError(f"{command.name} {param.name}: a clamping FloatRange has no finite equivalent")
                param.type = FiniteFloat(t.min, t.max, t.min_open, t.max_open)
            elif t is click.FLOAT or type(t) is click.types.FloatParamType:
                param.type = FiniteFloat()


def _field(path: str):
    """The scene model's field at a dotted path (``"render.width"``) as an annotated type, or None."""
    from pydantic import BaseModel

    from .scene import Scene

    model: type[BaseModel] = Scene
    *tables, leaf = path.split(".")
    for key in tables:
        info = model.model_fields.get(key)
        if info is None or not (isinstance(info.annotation, type) and issubclass(info.annotation, BaseModel)):
            return None
        model = info.annotation
    info = model.model_fields.get(leaf)
    if info is None:
        return None
    return Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation


def show(value) -> str:
    """An option's value as typed: ``0 0 50`` for a triple."""
    if isinstance(value, (list, tuple)):
        return " ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def check_option(option: str, path: str, value) -> None:
    """One option's value against the constraints of the scene field it sets; the error names the option."""
    for v in value if isinstance(value, (list, tuple)) else [value]:
        if isinstance(v, (int, float)) and not isinstance(v, bool) and not abs(v) <= NUMBER_MAX:
            raise ConfigError(f"{option} = {show(value)}: out of range (at most {NUMBER_MAX:g} in size)")
    kind = _field(path)
    if kind is None:
        return
    try:
        TypeAdapter(kind, config=ConfigDict(strict=True, allow_inf_nan=False)).validate_python(value)
    except ValidationError as err:
        e = err.errors()[0]
        raise ConfigError(f"{option} = {show(value)}: {e['msg'].removeprefix('Value error, ')}") from None


def option_overrides(options: dict[str, tuple[str, object]]) -> tuple[dict, dict]:
    """The options given (option name -> (dotted scene path, value); a value None: not given) and the scene
    overrides they make (nested tables, as warpfly.scene.load_scene takes them), for :func:`load_with_options`."""
    given = {k: v for k, v in options.items() if v[1] is not None}
    over: dict = {}
    for path, value in given.values():
        table, _, field = path.partition(".")
        over.setdefault(table, {})[field] = value
    return given, over


def load_with_options(scene, overrides: dict, options: dict[str, tuple[str, object]], derived: dict | None = None):
    """The scene with the options' overrides (nested tables, as warpfly.scene.load_scene takes them).
    ``options``: option name -> (dotted scene path, value), each checked alone first; then the scene file alone
    (its own errors blame the file); then both, where an error comes from the combination and names the options
    (and those of ``derived``, option name -> value, whose overrides are computed from the scene)."""
    from .scene import parse_scene, read_scene_text

    for option, (path, value) in options.items():
        check_option(option, path, value)
    text, where = read_scene_text(scene)  # read once: the file alone and with the overrides are the same text
    loaded = parse_scene(text, where)
    if not overrides:
        return loaded
    try:
        return parse_scene(text, where, overrides)
    except ConfigError as err:
        named = {opt: v for opt, (_, v) in options.items()} | (derived or {})
        given = " ".join(f"{opt} {show(v)}" for opt, v in named.items())
        raise ConfigError(f"with the options {given}: {err}") from None
