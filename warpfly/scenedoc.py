"""The scene file as data: a validated scene back to TOML text, its JSON schema, and the reference of every field
(dotted path, type, unit, default, bounds, description) generated from the pydantic model (docs/scene-fields.md)."""

from __future__ import annotations

import json
import math
import re
import types
import typing

from pydantic import BaseModel

from .scene import Scene

# ---------------------------------------------------------------------- TOML text of a scene


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v) or math.isinf(v):
            return {True: "inf", False: "-inf"}[v > 0] if math.isinf(v) else "nan"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items() if x is not None) + " }"
    raise TypeError(f"no TOML form for {type(v).__name__}")


def to_toml(scene: Scene) -> str:
    """The complete scene (every field, defaults filled in) as TOML text that :func:`warpfly.scene.parse_scene`
    reads back to an equal scene: top-level values first, then one table per section (inline tables inside)."""
    data = scene.model_dump(mode="json", exclude_none=True)
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]

    def table(path: list[str], d: dict) -> None:
        lines.append("")
        lines.append("[" + ".".join(_toml_key(p) for p in path) + "]")
        subs = []
        for k, v in d.items():
            if isinstance(v, dict) and path == ["species"]:
                subs.append((k, v))  # [species.NAME] tables
            else:
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs:
            table(path + [k], v)

    for k, v in data.items():
        if isinstance(v, dict):
            table([k], v)
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- schema and field reference
def json_schema() -> dict:
    """The scene file's JSON schema (from the pydantic model)."""
    return Scene.model_json_schema()


# a field's unit from its name's suffix (the scene's naming rule), else from a "[unit]" in its description
UNIT_SUFFIXES = (("_cm_s", "cm/s"), ("_cm2", "cm²"), ("_cm", "cm"), ("_deg_s", "deg/s"), ("_deg", "deg"),
                 ("_per_s", "1/s"), ("_seconds", "s"), ("_hz", "Hz"), ("_s", "s"), ("_g", "g"))
UNIT_OF_NAME = {"sky_color": "RGB in [0, 1]", "ground_color": "RGB in [0, 1]", "color": "RGB in [0, 1]",
                "colors": "RGB in [0, 1]", "fps": "1/s", "width": "px", "height": "px", "samples": "per pixel",
                "seconds": "s", "color_preference": "RGB in [0, 1]"}


def field_unit(name: str, description: str | None) -> str:
    """The unit of a scene field: by its name's suffix (``size_cm`` -> cm), by a "[unit]" in its description,
    or one of the few named ones (colours, pixels); "-" when it has none (counts, seeds, names, switches)."""
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    m = re.search(r"\[([^\]]+)\]\s*$", description or "")
    if m:
        return m.group(1)
    return UNIT_OF_NAME.get(name, "-")


def _type_name(t) -> str:
    origin = typing.get_origin(t)
    if origin is typing.Annotated:
        return _type_name(typing.get_args(t)[0])
    if origin is typing.Literal:
        return " \\| ".join(json.dumps(a) for a in typing.get_args(t))
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(t))
    if origin is list:
        (a,) = typing.get_args(t) or (typing.Any,)
        return f"list of {_type_name(a)}"
    if origin is dict:
        k, v = typing.get_args(t)
        return f"table of {_type_name(v)}"
    if t is type(None):
        return "none"
    return getattr(t, "__name__", str(t))


REQUIRED = "(required)"

# a bound's text: value >= / > / <= / < the number (annotated_types' metadata, as pydantic's Field(ge=...) stores it)
_COMPARISONS = (("ge", "≥"), ("gt", ">"), ("le", "≤"), ("lt", "<"))


def _number(v, scalar) -> str:
    return repr(float(v)) if scalar is float else str(v)


def bounds(t, metadata=(), where: str = "") -> list[str]:
    """A field's bounds from its type and metadata, one entry per place: ``""`` the value itself, ``[i]`` each item of
    a list, ``{k}`` each value of a table (nested: ``[i][j]``); an entry is its place and its limits, "3 items" or
    "≥ 2 items" for a list's length, "> 1", "≤ 100.0" for a number (written as the field's number type)."""
    origin = typing.get_origin(t)
    if origin is typing.Annotated:
        inner, *infos = typing.get_args(t)
        return bounds(inner, [*metadata, *(m for i in infos for m in getattr(i, "metadata", [i]))], where)
    if origin in (typing.Union, types.UnionType):
        return [b for a in typing.get_args(t) if a is not type(None) for b in bounds(a, metadata, where)]
    limits = []
    lo = next((m.min_length for m in metadata if hasattr(m, "min_length")), None)
    hi = next((m.max_length for m in metadata if hasattr(m, "max_length")), None)
    if lo is not None and lo == hi:
        limits.append(f"{lo} items")
    else:
        limits += [f"≥ {lo} items"] if lo is not None else []
        limits += [f"≤ {hi} items"] if hi is not None else []
    scalar = t if t in (int, float) else None
    for m in metadata:
        for name, sign in _COMPARISONS:
            if scalar is not None and getattr(m, name, None) is not None:
                limits.append(f"{sign} {_number(getattr(m, name), scalar)}")
    out = [(f"{where} " if where else "") + ", ".join(limits)] if limits else []
    if origin is list:
        out += bounds(typing.get_args(t)[0], (), where + "[i]" if "[i]" not in where else where + "[j]")
    elif origin is dict:
        out += bounds(typing.get_args(t)[1], (), where + "{k}")
    return out


def fields(model: type[BaseModel] = Scene, prefix: str = "") -> list[dict]:
    """Every field of the scene model, depth first: dotted path, type, unit, default (JSON), bounds, description."""
    out = []
    for name, f in model.model_fields.items():
        path = f"{prefix}{name}"
        ann = f.annotation
        sub = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
        if sub is not None:
            out += fields(sub, path + ".")
            continue
        default = REQUIRED if f.is_required() else f.get_default(call_default_factory=True)
        if isinstance(default, BaseModel):
            default = default.model_dump(mode="json")
        elif isinstance(default, list) and default and isinstance(default[0], BaseModel):
            default = [d.model_dump(mode="json") for d in default]
        item_model = _list_item_model(ann)
        out.append({"path": path, "type": _type_name(ann), "unit": field_unit(name, f.description),
                    "default": default, "bounds": "; ".join(bounds(ann, f.metadata)), "description": f.description or ""})
        if item_model is not None:
            out += fields(item_model, path + "[].")
    return out


def _list_item_model(t):
    if typing.get_origin(t) is list:
        (a,) = typing.get_args(t)
        if isinstance(a, type) and issubclass(a, BaseModel):
            return a
    return None


def fields_markdown() -> str:
    """The field reference as Markdown (docs/scene-fields.md is this text; a test checks they agree)."""
    head = ["# Scene fields", "",
            "Generated from the scene model (`warpfly/scene.py`) by `python -m warpfly.scenedoc > docs/scene-fields.md`;",
            "`tests/test_scenedoc.py` checks that this file is up to date. `warpfly scenes --schema` prints the same",
            "model as a JSON schema. Units: the field name's suffix (`_cm`, `_s`, `_cm_s`, `_deg`) or the description's",
            "bracket; `-` for counts, seeds, names and switches. `[]` marks the fields of each entry of a list. Bounds: of",
            "the value, of each item of a list (`[i]`, nested `[j]`) or each value of a table (`{k}`); the checks across",
            "fields (a range in order, what must lie in the world, the camera's reach) come on top.", "",
            "| field | type | unit | default | bounds | description |", "|---|---|---|---|---|---|"]
    rows = []
    for f in fields():
        d = f["default"]
        default = "none" if d is None else d if d == REQUIRED else json.dumps(d, ensure_ascii=False)
        if len(default) > 60:
            default = default[:57] + "..."
        cells = [f"`{f['path']}`", f["type"], f["unit"], f"`{default}`" if default else "", f["bounds"],
                 f["description"]]
        rows.append("| " + " | ".join(c.replace("|", "\\|") if i != 1 else c for i, c in enumerate(cells)) + " |")
    return "\n".join(head + rows) + "\n"


if __name__ == "__main__":
    print(fields_markdown(), end="")
