"""Property-based tests (hypothesis) of what warpfly reads back: real checkpoints and trajectories made by
warpfly, damaged at random (truncated, an array reshaped or dropped, non-finite numbers, bytes flipped, another
scene swapped in), are refused with one line naming the file, and nothing is written.

Budget as tests/test_fuzz.py's (tests/fuzzing.py): ``WARPFLY_FUZZ=long python -m pytest -q
tests/test_fuzz_damage.py`` runs a much longer one by hand (see docs/reliability.md).
"""

import json
import random
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from fuzzing import budget


@pytest.fixture(scope="module")
def real_inputs(tmp_path_factory):
    """What warpfly reads back, made by warpfly: two interrupted `simulate --checkpoint` runs (a scene's into a
    .zarr, a species mix's into an .npz) and the small scene's trajectory written by the CLI as .zarr and .npz."""
    from damage import cli as forked_cli
    from damage import interrupted_simulation
    from small_world import SCENE

    folder = tmp_path_factory.mktemp("real")
    interrupted_simulation(folder, "scene", ".zarr")
    interrupted_simulation(folder, "species", ".npz")
    (folder / "small.toml").write_text(SCENE)
    for out in ("traj.zarr", "traj.npz"):
        code, text = forked_cli(["simulate", "--scene", "small.toml", "--seconds", "0.2", "--out", out, "-q"], folder)
        assert code == 0, text
    return folder


OTHER_SCENES = {"more ageha": ("ageha = 4", "ageha = 9"), "fewer monshiro": ("monshiro = 3", "monshiro = 1"),
                "another species": ("monshiro = 3", "ruri_tateha = 3"), "more flowers": ("count = 6", "count = 11")}


TARGETS = ["scene-ck.npz", "species-ck.npz", "traj.zarr", "traj.npz"]
DAMAGES = ["truncate", "reshape", "drop", "nan", "flip", "swap"]


def _damage_npz(path: Path, kind: str, rnd, checkpoint: bool) -> None:
    from damage import rewrite_checkpoint, rewrite_npz

    data = path.read_bytes()
    if kind == "truncate":
        path.write_bytes(data[:rnd.randrange(0, len(data))])
        return
    if kind == "flip":
        b = bytearray(data)
        for _ in range(rnd.randint(1, 8)):
            b[rnd.randrange(len(b))] ^= 1 << rnd.randrange(8)
        path.write_bytes(bytes(b))
        return

    def edit_arrays(e: dict) -> None:
        keys = sorted(k for k in e if k != "meta" and not k.startswith("attrs.") and not k.endswith(".__null__"))
        if kind == "drop":
            keys += [] if checkpoint else ["attrs.complete", "attrs.frames", "attrs.butterflies", "attrs.fps"]
            e.pop(rnd.choice(keys))
        elif kind == "reshape":
            k = rnd.choice([k for k in keys if e[k].ndim and e[k].size > 1])
            v = e[k]
            e[k] = rnd.choice([v.reshape(-1), v[:-1], np.concatenate([v, v[-1:]]), v.reshape(v.shape[0], -1)[..., :1]]) \
                if v.ndim == 1 or rnd.random() < 0.8 else v.reshape(v.shape[0] * v.shape[1], *v.shape[2:])
            if e[k].shape == v.shape:
                e[k] = v[:-1]
        elif kind == "nan":
            k = rnd.choice([k for k in keys if e[k].dtype.kind == "f" and e[k].size])
            v = e[k].copy()
            v.flat[rnd.randrange(v.size)] = rnd.choice([np.nan, np.inf, -np.inf, 3e38])
            e[k] = v

    if kind == "swap":
        old, new = OTHER_SCENES[rnd.choice(sorted(OTHER_SCENES))]
        if checkpoint and "species" in path.name:
            mixes = [[["ageha", 2], ["monshiro", 3]], [["ageha", 3], ["ruri_tateha", 2]], [["ageha", 4], ["monshiro", 2]]]
            rewrite_checkpoint(path, path, lambda a, m: m["run"].__setitem__("mix", rnd.choice(mixes)))
        elif checkpoint:
            rewrite_checkpoint(path, path, lambda a, m: m["world"].__setitem__(
                "scene_toml", m["world"]["scene_toml"].replace(old, new, 1)))
        else:
            rewrite_npz(path, path, lambda e: e.__setitem__(
                "attrs.scene_toml", np.asarray(str(e["attrs.scene_toml"]).replace(old, new, 1))))
    elif checkpoint:
        rewrite_checkpoint(path, path, lambda a, m: edit_arrays(a) if kind != "drop" or rnd.random() < 0.9
                           else m.clear())
    else:
        rewrite_npz(path, path, edit_arrays)


def _damage_zarr(store: Path, kind: str, rnd) -> None:
    from damage import zarr_attrs, zarr_write

    names = sorted(p.name for p in store.iterdir() if p.is_dir())
    chunks = sorted(p for p in store.rglob("c/**/*") if p.is_file())
    if kind == "truncate":
        f = rnd.choice(chunks)
        f.write_bytes(f.read_bytes()[:rnd.randrange(f.stat().st_size)])
    elif kind == "flip":
        f = rnd.choice(chunks)
        b = bytearray(f.read_bytes())
        for _ in range(rnd.randint(1, 4)):
            b[rnd.randrange(len(b))] ^= 1 << rnd.randrange(8)
        f.write_bytes(bytes(b))
    elif kind == "drop":
        if rnd.random() < 0.5:
            rnd.choice(chunks).unlink()
        else:
            shutil.rmtree(store / rnd.choice(names))
    elif kind == "reshape":
        k = rnd.choice(names)
        meta = json.loads((store / k / "zarr.json").read_text())
        shape = meta["shape"]
        axis = rnd.randrange(len(shape))
        shape[axis] = max(0, shape[axis] + rnd.choice([-1, 1, 5]))
        (store / k / "zarr.json").write_text(json.dumps(meta))
    elif kind == "nan":
        import zarr

        k = rnd.choice([n for n in names if zarr.open_group(str(store), mode="r")[n].dtype.kind == "f"
                        and zarr.open_group(str(store), mode="r")[n].size])
        value = rnd.choice([np.nan, np.inf, -np.inf, 3e38])
        zarr_write(store, k, lambda v: v.__setitem__(np.unravel_index(rnd.randrange(v.size), v.shape), value))
    elif kind == "swap":
        old, new = OTHER_SCENES[rnd.choice(sorted(OTHER_SCENES))]
        zarr_attrs(store, lambda a: a.__setitem__("scene_toml", a["scene_toml"].replace(old, new, 1)))


@pytest.mark.parametrize("kind", DAMAGES)
@pytest.mark.parametrize("target", TARGETS)
@budget(ci=3, long=60)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_damaged_checkpoint_or_trajectory_is_refused_and_nothing_is_written(real_inputs, tmp_path_factory, target,
                                                                             kind, seed):
    """Real checkpoints and trajectories made by warpfly, damaged (truncated, an array reshaped or dropped, a NaN,
    an infinity or 3e38 put in, bytes flipped, another scene's population or species swapped in), then resumed
    (`simulate --resume`) or exported (`export --from ... --out one.glb`): exit 2 with one line and the folder as it
    was; never a signal death, never a traceback, never exit 0 with an output. (Exit 0 only where the damage left
    every array as it was: a flipped bit in a zip header field nothing reads.)"""
    from damage import cli as forked_cli
    from damage import npz_content, relocate, same_content, snapshot

    rnd = random.Random(seed)  # (file sizes vary from copy to copy: the damage's choices from a seed)
    folder = tmp_path_factory.mktemp("damaged")
    shutil.rmtree(folder)
    relocate(real_inputs, folder)
    path = folder / target
    original = npz_content(path) if path.suffix == ".npz" else None
    if path.suffix == ".zarr":
        _damage_zarr(path, kind, rnd)
    else:
        _damage_npz(path, kind, rnd, checkpoint=target.endswith("-ck.npz"))
    harmless = original is not None and same_content(original, npz_content(path))
    before = snapshot(folder)
    if target.endswith("-ck.npz"):
        args = ["simulate", "--resume", target, "-q"]
    else:
        args = ["export", "--from", target, "--out", "one.glb", "-q"]
    code, text = forked_cli(args, folder)
    event(f"exit {code}")
    assert code >= 0, f"signal {-code}"
    assert "Traceback" not in text, text
    if harmless and code == 0:
        return
    lines = [ln for ln in text.splitlines() if ln.strip()]
    # refused naming the file; or, for a state that is valid but not the run's, stopped by the blow-up guard
    named = target in lines[0] if lines else False
    assert code == 2 and len(lines) == 1 and lines[0].startswith("warpfly: error: ") and (
        named or "numerical blow-up" in lines[0]), (kind, text)
    assert snapshot(folder) == before, kind
