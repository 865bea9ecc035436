"""Helpers of the tests that damage what warpfly reads back (tests/test_untrusted.py, tests/test_fuzz_damage.py): real
checkpoints and trajectories made by warpfly, rewritten with one thing wrong, and the CLI run on them in a
forked child, so that a crash (a signal) is reported as such instead of taking pytest down."""

import json
import os
import pickle
import traceback
from pathlib import Path

import numpy as np
from click.testing import CliRunner

from small_world import SCENE


def cli(args, cwd) -> tuple[int, str]:
    """``warpfly ARGS`` run in ``cwd`` in a forked child: (exit code, stdout + stderr). A signal death is the
    negative signal number; an exception escaping the CLI (a traceback) is exit 1 with the traceback appended."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        try:
            os.close(r)
            os.chdir(cwd)
            res = CliRunner().invoke(main_group(), [str(a) for a in args])
            text = res.output
            if res.exception is not None and not isinstance(res.exception, SystemExit):
                text += "Traceback\n" + "".join(traceback.format_exception(*res.exc_info))
            with os.fdopen(w, "wb") as fh:
                pickle.dump((res.exit_code, text), fh)
        finally:
            os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as fh:
        data = fh.read()
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        return -os.WTERMSIG(status), ""
    return pickle.loads(data) if data else (-999, "the child died without a word")


def main_group():
    from warpfly.cli import main

    return main


def snapshot(folder: Path) -> dict:
    """Every file and folder under ``folder`` (hidden ones too) with its size and modification time."""
    out = {}
    for p in sorted(Path(folder).rglob("*")):
        st = p.lstat()
        out[str(p.relative_to(folder))] = (p.is_dir(), st.st_size, st.st_mtime_ns)
    return out


def refused(code: int, text: str, *needles) -> None:
    """Exit 2 with one line naming every needle: no traceback, no signal."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert code == 2, (code, text)
    assert len(lines) == 1 and lines[0].startswith("warpfly: error: "), text
    for n in needles:
        assert n in lines[0], (n, lines[0])


def interrupted_simulation(folder: Path, kind: str, suffix: str, at: int = 3, frames: int = 8) -> Path:
    """A `simulate --checkpoint` run stopped at frame ``at`` of ``frames`` in ``folder``: its checkpoint (the
    path returned) and its hidden partial output. ``kind``: "scene" (the small scene) or "species"."""
    from warpfly import record
    from warpfly.scene import load_scene

    folder = Path(folder)
    (folder / "small.toml").write_text(SCENE)
    if kind == "scene":
        run = record.SceneRun.from_scene(load_scene(folder / "small.toml"), device="cpu")
    else:
        run = record.SpeciesRun([("ageha", 3), ("monshiro", 2)], seed=1, coefficients="wang2004_re1000", fps=60.0,
                                device="cpu")
    step = run.step

    def interrupted():
        if run.frame == at:
            raise KeyboardInterrupt
        step()

    run.step = interrupted
    ck = folder / f"{kind}-ck.npz"
    try:
        record.record(run, folder / f"{kind}-run{suffix}", frames, checkpoint_path=ck, every_s=1e-9)
    except KeyboardInterrupt:
        pass
    return ck


def rewrite_checkpoint(src: Path, dst: Path, edit) -> None:
    """``dst``: the checkpoint ``src`` with ``edit(arrays, meta)`` applied (both changed in place)."""
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("meta")))
    edit(arrays, meta)
    with open(dst, "wb") as fh:
        np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)


def rewrite_npz(src: Path, dst: Path, edit) -> None:
    """``dst``: the .npz trajectory ``src`` with ``edit(entries)`` applied (a dict of its arrays, changed in place)."""
    with np.load(src, allow_pickle=False) as z:
        entries = {k: z[k] for k in z.files}
    edit(entries)
    with open(dst, "wb") as fh:
        np.savez(fh, **entries)


def zarr_attrs(store: Path, edit) -> None:
    """Edits a Zarr group's attributes in place (``edit(attrs)``), as a text editor would in zarr.json."""
    meta = json.loads((store / "zarr.json").read_text())
    edit(meta["attributes"])
    (store / "zarr.json").write_text(json.dumps(meta))


def zarr_write(store: Path, name: str, edit) -> None:
    """Rewrites one array of a Zarr trajectory through zarr (``edit(values)`` changes the NumPy copy in place)."""
    import zarr

    arr = zarr.open_group(str(store), mode="r+")[name]
    values = np.asarray(arr[...])
    edit(values)
    arr[...] = values


def relocate(src: Path, dst: Path) -> None:
    """A copy of a folder of interrupted runs (tests/damage.py interrupted_simulation) whose checkpoints point to
    their partial outputs in the copy (the paths in a checkpoint are absolute)."""
    import shutil

    shutil.copytree(src, dst, symlinks=True)
    old, new = str(Path(src).resolve()), str(Path(dst).resolve())
    for ck in Path(dst).glob("*-ck.npz"):
        def move(arrays, meta):
            rec = meta["record"]
            rec["out"] = rec["out"].replace(old, new)
            for key in ("tmp", "path"):
                rec["cursor"][key] = rec["cursor"][key].replace(old, new)
        rewrite_checkpoint(ck, ck, move)


def npz_content(path: Path):
    """The arrays of an .npz (None if it does not read), to tell a harmless byte flip from a damaging one."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception:  # noqa: BLE001 (any failure to read is damage)
        return None


def same_content(a, b) -> bool:
    return a is not None and b is not None and a.keys() == b.keys() and all(
        a[k].dtype == b[k].dtype and a[k].shape == b[k].shape and np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f") for k in a)
