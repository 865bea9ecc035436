"""A resume continues only the hidden partial output its checkpoint names, as that checkpoint's run left it: gone,
or replaced by a link to a folder elsewhere, the resume is refused in one line before anything is written (a
resume through the link would fill, move and remove a folder the user keeps elsewhere)."""

import shutil

import pytest
from damage import cli, interrupted_simulation, refused, snapshot


def _partial(folder, kind, suffix):
    """The interrupted run's one hidden partial output in ``folder``."""
    found = [p for p in folder.iterdir() if p.name.startswith(f".{kind}-run{suffix}.") and p.name.endswith(".partial")]
    assert len(found) == 1, sorted(p.name for p in folder.iterdir())
    return found[0]


@pytest.mark.parametrize("suffix", [".zarr", ".npz"])
def test_a_resume_whose_partial_output_is_gone_is_refused(tmp_path, suffix):
    ck = interrupted_simulation(tmp_path, "scene", suffix)
    shutil.rmtree(_partial(tmp_path, "scene", suffix))
    before = snapshot(tmp_path)
    code, text = cli(["simulate", "--resume", ck, "-q"], tmp_path)
    refused(code, text, "--resume = ", ck.name, "its partial output", "is gone (cannot resume)")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("suffix", [".zarr", ".npz"])
def test_a_resume_whose_partial_output_became_a_link_elsewhere_is_refused(tmp_path, suffix):
    folder = tmp_path / "runs"
    folder.mkdir()
    ck = interrupted_simulation(folder, "scene", suffix)
    partial = _partial(folder, "scene", suffix)
    elsewhere = tmp_path / "kept-elsewhere"
    shutil.move(partial, elsewhere)
    partial.symlink_to(elsewhere, target_is_directory=True)
    before, kept = snapshot(folder), snapshot(elsewhere)
    code, text = cli(["simulate", "--resume", ck, "-q"], folder)
    refused(code, text, "--resume = ", ck.name, "its partial output", "is gone (cannot resume)")
    assert snapshot(folder) == before and snapshot(elsewhere) == kept
    assert not (folder / f"scene-run{suffix}").exists()
