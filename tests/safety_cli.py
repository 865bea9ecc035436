"""What the output-safety tests share (tests/test_safety.py, test_safety_signals.py, test_safety_messages.py): the
small scene drawn tiny, a fresh current folder holding it, the CLI run in this process, the one-line-error check."""

import pytest
from click.testing import CliRunner

from warpfly.cli import main
from warpfly.scene import load_scene
from test_scene import BASE

SCENE = BASE + """[render]
width = 64
height = 48
fps = 30.0
seconds = 0.1
"""  # tests/test_scene.py's small scene (400 x 400 x 200 cm, 3 flowers, 2 Ageha), drawn tiny


@pytest.fixture
def here(tmp_path, monkeypatch):
    """A fresh current folder holding base.toml."""
    (tmp_path / "base.toml").write_text(SCENE)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def cli(*args):
    """``warpfly ARGS`` in this process: (exit code, stdout, stderr); an exception escaping the CLI fails the test
    (it would have been a traceback)."""
    r = CliRunner().invoke(main, list(args))
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"warpfly {' '.join(args)} raised {r.exception!r}") from r.exception
    return r.exit_code, r.stdout, r.stderr


def one_line_error(code, err, *needles):
    """Exit 2 (or the code given first), one line on stderr naming every needle, no traceback."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warpfly: error: "), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def _mine():
    from warpfly.species import PRESETS

    fields = PRESETS["ageha"].model_dump(exclude_none=True)
    fields.pop("shape")
    return "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in fields.items()) + "\n"


MINE = _mine()  # a custom species' table (Ageha's fields)


def hidden(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))



def load_scene_text(tmp_path, text=SCENE):
    p = tmp_path / "base.toml"
    p.write_text(text)
    return load_scene(p)


def as_a_terminal_gives_it():
    """A child's signals as a user's terminal gives them (Popen's preexec_fn): SIGINT at its default and none of
    SIGINT, SIGTERM, SIGHUP blocked. In full-suite runs the suite's own process came to hold another state after
    some earlier test, which a child inherits: the Ray Ctrl-C tests' commands then ignored Ctrl-C (issue 28)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM, signal.SIGHUP})
