"""docs/blender.md's costs are the ones its script measured: the block between its markers is what
benchmarks/blender_doc.py writes from the newest saved log, and the side-by-side image is there."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("blender_doc", ROOT / "benchmarks" / "blender_doc.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_doc_s_costs_are_the_saved_log_s():
    """The block is regenerated from the log and compared (planted: a frame time edited in the doc fails); the
    log's frames have one render time each; the image is the two 640 x 360 frames side by side."""
    from PIL import Image

    bd = _script()
    log = json.loads(bd.newest_log().read_text())
    assert len(log["cycles"]["frame_seconds"]) == log["frames"] and all(s > 0 for s in log["cycles"]["frame_seconds"])
    text = bd.DOC.read_text()
    got = text[text.index(bd.MARK[0]) + len(bd.MARK[0]):text.index(bd.MARK[1])]
    assert got == "\n" + bd.block(log)
    assert Image.open(bd.IMAGE).size == (1280, 360)


def test_the_doc_s_shares_of_light_through_wings_and_plants_are_the_code_s():
    from warpfly.blender.stage import PLANT_TRANSLUCENCY, WING_TRANSLUCENCY

    text = _script().DOC.read_text()
    assert f"wings ({round(100 * WING_TRANSLUCENCY)} %)" in text and f"plants ({round(100 * PLANT_TRANSLUCENCY)} %)" in text
