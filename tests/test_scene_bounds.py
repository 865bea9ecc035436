"""Every bound in docs/scene-fields.md, just inside and just outside (issue 28): the doc's table is parsed (its
bounds column: a number's ≥ / > / ≤ / <, a list's length, for the value, each item `[i]` or each table value
`{k}`; its type column's choices), and each bound becomes two cases: the nearest value inside loads, the nearest
outside (the next float, or the next integer; a choice's neighbour) is refused with one ConfigError naming the
field's exact location. The doc is the spec: a bound changed in the model but not in the doc fails here (and
tests/test_scenedoc.py says the doc is stale); a bound of the model the doc leaves out fails the coverage test,
which walks the pydantic model itself. The bounds the validators add (ranges in order and above their floor, areas
positive and within the world, what must lie in the world, the camera's reach, even frame sizes, the number
limit) are listed by hand below, computed from the scene's constants.

Values are set by dotted path on a small base scene (warpfly.scene.parse_scene's ``paths``), the rest of the
scene at its defaults."""

import json
import math
import re
import types
import typing
from pathlib import Path

import annotated_types as at
import numpy as np
import pytest
from pydantic import BaseModel

from warpfly.errors import ConfigError
from warpfly.scene import CAMERA_REACH, NUMBER_MAX, WORLD_MAX_CM, Scene, parse_scene

DOC = Path(__file__).resolve().parents[1] / "docs" / "scene-fields.md"
BASE = """
[world]
size_cm = [1000.0, 1000.0, 1000.0]
[population]
mix = { ageha = 2, monshiro = 1 }
"""
SIDE, TOP = 1000.0, 1000.0
# a valid value for the fields whose default is none or empty (the bounds of their items need one to vary)
SAMPLES = {
    "flowers.area_cm": [100.0, 100.0],
    "flowers.colors": [[0.5, 0.5, 0.5]],
    "flowers.explicit[].position_cm": [0.0, 0.0],
    "flowers.explicit[].color": [0.5, 0.5, 0.5],
    "population.mix": {"ageha": 2, "monshiro": 1},
    "population.area_cm": [100.0, 100.0],
    "behaviour.color_preference": {"ageha": [0.5, 0.5, 0.5]},
    "behaviour.obstacles[].center_cm": [0.0, 0.0, 0.0],
    "behaviour.obstacles[].radius_cm": 10.0,
    "behaviour.obstacles[].height_cm": 50.0,
    "camera.path_cm": [[0.0, 0.0, 100.0], [100.0, 0.0, 100.0]],
    "camera.path_seconds": 5.0,
    "camera.look_height_cm": 50.0,
}
ENTRIES = {"flowers.explicit": {"kind": "daisy", "position_cm": [0.0, 0.0]},
           "behaviour.obstacles": {"shape": "cylinder", "center_cm": [0.0, 0.0, 0.0], "radius_cm": 10.0,
                                   "height_cm": 50.0}}
KINDS = {"≥": "ge", ">": "gt", "≤": "le", "<": "lt"}


def doc_rows() -> list[dict]:
    """The table of docs/scene-fields.md: path, type, bounds of each row."""
    rows = []
    for line in DOC.read_text(encoding="utf-8").splitlines():
        if not line.startswith("| `"):
            continue
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]
        rows.append({"path": cells[0].strip("`"), "type": cells[1].replace("\\|", "|"), "bounds": cells[4]})
    return rows


def parse_loc(text: str) -> tuple:
    return tuple("item" if m == "[i]" or m == "[j]" else "value" for m in re.findall(r"\[i\]|\[j\]|\{k\}", text))


def doc_constraints(row: dict) -> list[tuple]:
    """(loc, kind, bound, number type) of a doc row: its bounds column, and its type column's choices."""
    out = []
    for entry in filter(None, row["bounds"].split("; ")):
        m = re.fullmatch(r"((?:\[i\]|\[j\]|\{k\})*) ?(.*)", entry)
        loc = parse_loc(m.group(1))
        for limit in m.group(2).split(", "):
            if (n := re.fullmatch(r"(\d+) items", limit)):
                out += [(loc, "min_length", int(n.group(1)), None), (loc, "max_length", int(n.group(1)), None)]
            elif (n := re.fullmatch(r"([≥≤]) (\d+) items", limit)):
                out.append((loc, "min_length" if n.group(1) == "≥" else "max_length", int(n.group(2)), None))
            else:
                sign, number = limit.split(" ")
                tp = float if re.search(r"[.eE]|inf", number) else int
                out.append((loc, KINDS[sign], tp(number), tp))
    t = row["type"].removesuffix(" or none")
    loc = ()
    while t.startswith("list of "):
        t, loc = t.removeprefix("list of "), (*loc, "item")
    try:
        choices = tuple(json.loads(c) for c in t.split(" | "))
    except json.JSONDecodeError:
        choices = None
    if choices is not None and len(choices) > 1:
        out.append((loc, "literal", choices, None))
    return out


def field_info(path: str):
    model: type[BaseModel] = Scene
    *heads, leaf = path.replace("[]", "").split(".")
    for h in heads:
        ann = model.model_fields[h].annotation
        if typing.get_origin(ann) is list:
            ann = typing.get_args(ann)[0]
        model = ann
    return model.model_fields[leaf]


def model_constraints(tp, meta, loc=()):
    """(loc, kind, bound) of every constraint of a field's type in the pydantic model (not the doc)."""
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        inner, *infos = typing.get_args(tp)
        yield from model_constraints(inner, [*meta, *(m for i in infos for m in getattr(i, "metadata", [i]))], loc)
        return
    if origin in (typing.Union, types.UnionType):
        for a in typing.get_args(tp):
            if a is not type(None):
                yield from model_constraints(a, meta, loc)
        return
    if origin is typing.Literal:
        yield loc, "literal", typing.get_args(tp)
        return
    for m in meta:
        for kind, cls in (("ge", at.Ge), ("gt", at.Gt), ("le", at.Le), ("lt", at.Lt), ("min_length", at.MinLen),
                          ("max_length", at.MaxLen)):
            if isinstance(m, cls):
                yield loc, kind, getattr(m, kind)
    if origin is list:
        yield from model_constraints(typing.get_args(tp)[0], [], (*loc, "item"))
    elif origin is dict:
        yield from model_constraints(typing.get_args(tp)[1], [], (*loc, "value"))


def sample(path: str):
    if path in SAMPLES:
        return SAMPLES[path]
    d = field_info(path).get_default(call_default_factory=True)
    return d.model_dump() if isinstance(d, BaseModel) else d


def put(value, loc, leaf):
    """``value`` with the element at ``loc`` replaced by ``leaf`` (a function of the old element)."""
    if not loc:
        return leaf(value)
    if loc[0] == "item":
        return [put(value[0], loc[1:], leaf), *value[1:]]
    k = next(iter(value))
    return {**value, k: put(value[k], loc[1:], leaf)}


def where(path: str, loc, value) -> str:
    """The location an error names: flowers.explicit[].height_cm -> flowers.explicit.0.height_cm, an item's index,
    a table value's key."""
    out = path.replace("[]", ".0")
    node = value
    for step in loc:
        if step == "item":
            out += ".0"
            node = node[0]
        else:
            k = next(iter(node))
            out += f".{k}"
            node = node[k]
    return out


def nudge(bound, tp, up: bool):
    if tp is int:
        return bound + (1 if up else -1)
    return float(np.nextafter(float(bound), math.inf if up else -math.inf))


def generated_cases():
    """(id, path, value, loads?, loc) for both sides of every bound of the doc."""
    cases = []
    for row in doc_rows():
        path = row["path"]
        for loc, kind, bound, tp in doc_constraints(row):
            base = sample(path)
            tag = f"{path}{''.join('[0]' if s == 'item' else '{v}' for s in loc)} {kind}"
            if kind in ("min_length", "max_length"):
                def resize(n):
                    return lambda old: (list(old) + [old[-1]] * n)[:n]
                for ok, n in ((True, bound), (False, bound - 1 if kind == "min_length" else bound + 1)):
                    if n >= 0:
                        cases.append((f"{tag} {n}", path, put(base, loc, resize(n)), ok, loc))
                continue
            if kind == "literal":
                for v in bound:
                    cases.append((f"{tag} {v!r}", path, put(base, loc, lambda old, v=v: v), True, loc))
                if all(isinstance(v, int) for v in bound):  # the nearest whole numbers that are not choices
                    bad = [next(v for v in range(max(bound) + 1, max(bound) + 99) if v not in bound),
                           next(v for v in range(min(bound) + 1, max(bound) + 99) if v not in bound)]
                else:  # a choice misspelt (as a user would: a capital, a plural)
                    bad = [bound[0].capitalize(), bound[-1] + "s"]
                for v in bad:
                    cases.append((f"{tag} {v!r}", path, put(base, loc, lambda old, v=v: v), False, loc))
                continue
            inside = bound if kind in ("ge", "le") else nudge(bound, tp, up=kind == "gt")
            outside = nudge(bound, tp, up=kind == "le") if kind in ("ge", "le") else bound
            for ok, v in ((True, inside), (False, outside)):
                cases.append((f"{tag} {v!r}", path, put(base, loc, lambda old, v=v: v), ok, loc))
    return cases


CASES = generated_cases()


def load(paths: dict):
    return parse_scene(BASE, "bounds.toml", paths=paths)


def scene_paths(path: str, value) -> dict:
    """The dotted path and value to set: a field of a list entry is set as a one-entry list."""
    for entries, entry in ENTRIES.items():
        if path.startswith(entries + "[]."):
            return {entries: [{**entry, path.split(".")[-1]: value}]}
    return {path: value}


def test_the_doc_states_every_bound_of_the_model():
    """The doc's rows are the model's fields, and each row's bounds parsed from the doc are exactly those of the
    pydantic model (walked here: ge / gt / le / lt, lengths, choices, on the value, its items and table values)."""
    rows = doc_rows()
    from warpfly.scenedoc import fields

    assert [r["path"] for r in rows] == [f["path"] for f in fields()]
    for r in rows:
        f = field_info(r["path"])
        model = {(loc, kind, bound if kind == "literal" else float(bound))
                 for loc, kind, bound in model_constraints(f.annotation, list(f.metadata))}
        doc = {(loc, kind, bound if kind == "literal" else float(bound)) for loc, kind, bound, _ in doc_constraints(r)}
        assert doc == model, r["path"]
    covered = {c[1] for c in CASES}
    for must in ("world.size_cm", "render.width", "population.mix", "behaviour.dance_probability", "camera.fov_deg",
                 "flowers.explicit[].capacity", "behaviour.obstacles[].radius_cm", "render.samples", "flowers.kinds"):
        assert must in covered, must
    assert sum(not c[3] for c in CASES) >= 100


@pytest.mark.parametrize("name, path, value, ok, loc", CASES, ids=[c[0] for c in CASES])
def test_a_model_bound_just_inside_loads_and_just_outside_is_refused(name, path, value, ok, loc):
    paths = scene_paths(path, value)
    if ok:
        load(paths)
        return
    with pytest.raises(ConfigError) as err:
        load(paths)
    want = where(path, loc, value)
    assert f": {want} = " in str(err.value) or f": {want}: " in str(err.value), (want, str(err.value))


def up(x):
    return float(np.nextafter(x, math.inf))


def down(x):
    return float(np.nextafter(x, -math.inf))


DIAG = math.sqrt(SIDE * SIDE + SIDE * SIDE + TOP * TOP)
REACH = CAMERA_REACH * DIAG
FLOWER = {"kind": "daisy", "position_cm": [0.0, 0.0]}
CYL = {"shape": "cylinder", "center_cm": [0.0, 0.0, 0.0], "radius_cm": 10.0, "height_cm": 50.0}
SMALL_TOP = {"world.size_cm": [SIDE, SIDE, 500.0]}

# (what, paths just inside, paths just outside, the location the error names)
VALIDATORS = [
    ("flowers.height_cm floor 1", {"flowers.height_cm": [1.0, 60.0]}, {"flowers.height_cm": [down(1.0), 60.0]},
     "flowers.height_cm"),
    ("flowers.height_cm in order", {"flowers.height_cm": [60.0, 60.0]}, {"flowers.height_cm": [60.0, down(60.0)]},
     "flowers.height_cm"),
    ("population.height_cm floor 1", {"population.height_cm": [1.0, 60.0]},
     {"population.height_cm": [down(1.0), 60.0]}, "population.height_cm"),
    ("population.height_cm in order", {"population.height_cm": [90.0, 90.0]},
     {"population.height_cm": [90.0, down(90.0)]}, "population.height_cm"),
    ("population.height_cm under the world", {"population.height_cm": [60.0, TOP]},
     {"population.height_cm": [60.0, up(TOP)]}, "population.height_cm"),
    ("behaviour.feed_seconds floor 0", {"behaviour.feed_seconds": [0.0, 1.0]},
     {"behaviour.feed_seconds": [down(0.0), 1.0]}, "behaviour.feed_seconds"),
    ("behaviour.feed_seconds in order", {"behaviour.feed_seconds": [2.0, 2.0]},
     {"behaviour.feed_seconds": [2.0, down(2.0)]}, "behaviour.feed_seconds"),
    ("behaviour.dance_seconds floor 0", {"behaviour.dance_seconds": [0.0, 1.0]},
     {"behaviour.dance_seconds": [down(0.0), 1.0]}, "behaviour.dance_seconds"),
    ("behaviour.dance_seconds in order", {"behaviour.dance_seconds": [3.0, 3.0]},
     {"behaviour.dance_seconds": [3.0, down(3.0)]}, "behaviour.dance_seconds"),
    ("flowers.area_cm positive", {"flowers.area_cm": [up(0.0), 10.0]}, {"flowers.area_cm": [0.0, 10.0]},
     "flowers.area_cm"),
    ("flowers.area_cm within the world", {"flowers.area_cm": [SIDE, SIDE]}, {"flowers.area_cm": [up(SIDE), SIDE]},
     "flowers.area_cm"),
    ("population.area_cm positive", {"population.area_cm": [10.0, up(0.0)]}, {"population.area_cm": [10.0, 0.0]},
     "population.area_cm"),
    ("population.area_cm within the world", {"population.area_cm": [SIDE, SIDE]},
     {"population.area_cm": [SIDE, up(SIDE)]}, "population.area_cm"),
    ("flowers.kinds not empty", {"flowers.kinds": ["tulip"]}, {"flowers.kinds": []}, "flowers.kinds"),
    ("population.mix not all zero", {"population.mix": {"ageha": 1, "monshiro": 0}},
     {"population.mix": {"ageha": 0, "monshiro": 0}}, "population.mix"),
    ("a flower inside the world", {"flowers.explicit": [{**FLOWER, "position_cm": [SIDE / 2, -SIDE / 2]}]},
     {"flowers.explicit": [{**FLOWER, "position_cm": [up(SIDE / 2), 0.0]}]}, "flowers.explicit.0.position_cm"),
    ("a flower under the world's height", {**SMALL_TOP, "flowers.explicit": [{**FLOWER, "height_cm": down(500.0)}]},
     {**SMALL_TOP, "flowers.explicit": [{**FLOWER, "height_cm": 500.0}]}, "flowers.height_cm"),
    ("an obstacle inside the world (x)", {"behaviour.obstacles": [{**CYL, "center_cm": [SIDE / 2, 0.0, 0.0]}]},
     {"behaviour.obstacles": [{**CYL, "center_cm": [up(SIDE / 2), 0.0, 0.0]}]}, "behaviour.obstacles.0.center_cm"),
    ("an obstacle inside the world (z)", {"behaviour.obstacles": [{**CYL, "center_cm": [0.0, 0.0, -TOP]}]},
     {"behaviour.obstacles": [{**CYL, "center_cm": [0.0, 0.0, down(-TOP)]}]}, "behaviour.obstacles.0.center_cm"),
    ("an obstacle no larger than the world", {"behaviour.obstacles": [{**CYL, "radius_cm": DIAG}]},
     {"behaviour.obstacles": [{**CYL, "radius_cm": up(DIAG)}]}, "behaviour.obstacles.0.radius_cm"),
    ("a cylinder's height", {"behaviour.obstacles": [{**CYL, "height_cm": WORLD_MAX_CM}]},
     {"behaviour.obstacles": [{**CYL, "height_cm": up(WORLD_MAX_CM)}]}, "behaviour.obstacles.0.height_cm"),
    ("a cylinder has a height", {"behaviour.obstacles": [{**CYL, "shape": "sphere", "height_cm": None}]},
     {"behaviour.obstacles": [{**CYL, "height_cm": None}]}, "behaviour.obstacles.0.height_cm"),
    ("camera.position_cm within reach", {"camera.position_cm": [REACH, 0.0, TOP / 2]},
     {"camera.position_cm": [up(REACH), 0.0, TOP / 2]}, "camera.position_cm"),
    ("camera.look_at_cm within reach", {"camera.look_at_cm": [0.0, -REACH, TOP / 2]},
     {"camera.look_at_cm": [0.0, down(-REACH), TOP / 2]}, "camera.look_at_cm"),
    ("camera.orbit_radius_cm within reach", {"camera.orbit_radius_cm": REACH},
     {"camera.orbit_radius_cm": up(REACH)}, "camera.orbit_radius_cm"),
    ("camera.orbit_height_cm within reach", {"camera.orbit_height_cm": -REACH},
     {"camera.orbit_height_cm": down(-REACH)}, "camera.orbit_height_cm"),
    ("camera.follow_distance_cm within reach", {"camera.follow_distance_cm": REACH},
     {"camera.follow_distance_cm": up(REACH)}, "camera.follow_distance_cm"),
    ("a fixed camera 1 cm from what it looks at",
     {"camera.mode": "fixed", "camera.position_cm": [1.0, 0.0, 60.0], "camera.look_at_cm": [0.0, 0.0, 60.0]},
     {"camera.mode": "fixed", "camera.position_cm": [down(1.0), 0.0, 60.0], "camera.look_at_cm": [0.0, 0.0, 60.0]},
     "camera.position_cm"),
    ("camera.follow_index within the population", {"camera.mode": "follow", "camera.follow_index": 2},
     {"camera.mode": "follow", "camera.follow_index": 3}, "camera.follow_index"),
    ("camera.path_cm of 2 points", {"camera.path_cm": [[0.0, 0.0, 100.0], [1.0, 0.0, 100.0]]},
     {"camera.path_cm": [[0.0, 0.0, 100.0]]}, "camera.path_cm"),
    ("camera.path_cm's points differ", {"camera.path_cm": [[0.0, 0.0, 100.0], [up(0.0), 0.0, 100.0]]},
     {"camera.path_cm": [[0.0, 0.0, 100.0], [0.0, 0.0, 100.0]]}, "camera.path_cm"),
    ("render.width even", {"render.width": 18}, {"render.width": 17}, "render.width/height"),
    ("render.height even", {"render.height": 4318}, {"render.height": 4319}, "render.width/height"),
    ("no number above NUMBER_MAX", {"world.haze_distance_cm": NUMBER_MAX},
     {"world.haze_distance_cm": up(NUMBER_MAX)}, "world.haze_distance_cm"),
]


@pytest.mark.parametrize("what, inside, outside, named", VALIDATORS, ids=[v[0] for v in VALIDATORS])
def test_a_validator_bound_just_inside_loads_and_just_outside_is_refused(what, inside, outside, named):
    load(inside)
    with pytest.raises(ConfigError) as err:
        load(outside)
    # a model validator's error names its section, then the field ("flowers: height_cm = ...")
    msg = str(err.value)
    head, _, leaf = named.rpartition(".")
    assert any(f": {n} = " in msg or f": {n}: " in msg for n in (named, f"{head}: {leaf}")), (named, msg)
