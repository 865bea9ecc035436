"""warpfly/io.py's refusals say exactly what they found (issue 28: mutants the safety tests let through)."""

import pytest

from warpfly.errors import ConfigError
from warpfly.io import check_png_folder


@pytest.mark.parametrize("names, shown", [
    (["a.txt", "b.txt", "c.txt"], "(a.txt, b.txt, c.txt)"),  # all three, no "and 0 more"
    (["a.txt", "b.txt", "c.txt", "d.txt", "e.txt"], "(a.txt, b.txt, c.txt and 2 more)"),
])
def test_a_folder_of_other_files_is_refused_naming_three_and_counting_the_rest(tmp_path, monkeypatch, names, shown):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "frames"
    out.mkdir()
    for n in names + ["frame_000001.png", "render.json"]:  # a sequence's own files are not counted
        (out / n).write_text("x")
    with pytest.raises(ConfigError) as e:
        check_png_folder(out)
    assert f"the folder holds other files {shown};" in str(e.value)
