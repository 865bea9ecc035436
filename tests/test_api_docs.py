"""docs/api.md: every Python block of the notebook path runs, in order, in one namespace."""

import re
from pathlib import Path

DOC = Path(__file__).resolve().parent.parent / "docs" / "api.md"


def test_every_snippet_of_the_api_doc_runs(tmp_path, monkeypatch):
    """Loading a scene, stepping a world, drawing, a video, a trajectory, replay, a checkpoint, USD export."""
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) >= 7
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for k, code in enumerate(blocks):
        exec(compile(code, f"{DOC.name} block {k + 1}", "exec"), namespace)  # noqa: S102 (the doc's own code)
    for name in ("clip.mp4", "window.mp4", "run.zarr", "replay.mp4", "ck.npz", "swarm.usd", "frame.glb"):
        assert (tmp_path / name).exists(), name
