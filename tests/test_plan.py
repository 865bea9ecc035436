"""`warpfly render` builds one render plan from its options (warpfly.plan): what is rendered (the window, the
world's source), where it goes (the output's sink) and how it runs; every scene-field option reaches its field
through the one table, and `export --seed` is checked as the other commands' seeds are."""

import pytest

from warpfly import plan as wp_plan
from safety_cli import cli, here, one_line_error  # noqa: F401, F811 (here: a fixture)


@pytest.fixture
def plans(monkeypatch):
    """The plans `warpfly render` executes, caught instead of run (its summary is quiet)."""
    caught = []
    monkeypatch.setattr(wp_plan.RenderPlan, "execute", lambda self: caught.append(self) or {})
    return caught


def render(*args):
    code, _, err = cli("render", *args, "-q")
    assert code == 0, err


@pytest.mark.parametrize("args, run_as", [((), "process"), (("--checkpoint", "ck.npz"), "segments"),
                                          (("--chunks", "2"), "chunks")])
def test_the_options_say_how_a_render_runs(here, plans, args, run_as):
    render("base.toml", "--out", "a.mp4", "--frames", "4", "--start-frame", "2", *args)
    (p,) = plans
    assert (p.run_as, p.source, p.start_frame, p.frames, p.sink.kind) == (run_as, "live", 2, 4, "mp4")
    assert p.loaded.scene.render.width == 64  # the scene file's
    assert (p.checkpoint, p.every_s) == (("ck.npz", 300.0) if run_as == "segments" else (None, None))
    assert p.chunks["chunks"] == (2 if run_as == "chunks" else None)


def test_a_resume_is_a_plan_from_the_checkpoint(here, plans):
    render("--resume", "ck.npz")
    (p,) = plans
    assert (p.source, p.checkpoint, p.loaded, p.out, p.device) == ("checkpoint", "ck.npz", None, None, None)


def test_a_png_folder_is_the_plans_sink(here, plans):
    render("base.toml", "--out", "frames")
    assert plans[0].sink.kind == "png" and plans[0].sink.poster is None


def field(scene, dotted):
    table, name = dotted.split(".")
    return getattr(getattr(scene, table), name)


# each option of the table: the field it sets (written here, not read from the table) and a value unlike the
# small scene's, as the command line gives it
VALUES = {"--encoder": ("render.encoder", ["h264_nvenc"]), "--width": ("render.width", ["80"]),
          "--height": ("render.height", ["60"]), "--fps": ("render.fps", ["24"]),
          "--seconds": ("render.seconds", ["0.2"]), "--samples": ("render.samples", ["2"]),
          "--far": ("render.far", ["merged"]), "--seed": ("population.seed", ["7"]),
          "--follow": ("camera.follow_index", ["1"]), "--camera": ("camera.mode", ["fixed"]),
          "--camera-position": ("camera.position_cm", ["10", "20", "30"]),
          "--look-at": ("camera.look_at_cm", ["1", "2", "3"])}


def test_every_scene_option_reaches_its_field_through_the_one_table(here, plans):
    """Each option of warpfly.plan.SCENE_OPTIONS, given alone, sets exactly the field it names to the value
    given (read back from the plan's scene), and no other field of render, camera or population."""
    assert {opt for opt, _ in wp_plan.SCENE_OPTIONS.values()} == set(VALUES)
    render("base.toml", "--out", "base.mp4")
    base = plans.pop().loaded.scene
    for option, (dotted, args) in VALUES.items():
        render("base.toml", "--out", "o.mp4", option, *args)
        scene = plans.pop().loaded.scene
        got = field(scene, dotted)
        want = [float(v) for v in args] if len(args) == 3 else args[0]
        assert str(got) == str(want) or got == type(got)(want), (option, got, want)
        changed = {f"{t}.{k}" for t in ("render", "camera", "population")
                   for k, v in getattr(scene, t).model_dump().items() if getattr(base, t).model_dump()[k] != v}
        implied = {"camera.mode"} if option == "--follow" else set()
        assert changed - implied == {dotted}, (option, changed)


def test_export_seed_is_checked_as_an_option(here):
    """`export --seed -1` (and one past the largest seed) is refused as the other commands' --seed is, before any
    work: exit 2, one line naming --seed."""
    from warpfly.limits import SEED_MAX

    for bad in ("-1", str(SEED_MAX + 1)):
        code, _, err = cli("export", "base.toml", "--seed", bad, "--out", "s.usd")
        sim_code, _, sim_err = cli("simulate", "--scene", "base.toml", "--seed", bad, "--out", "s.npz")
        assert code == sim_code == 2, (err, sim_err)
        assert "--seed" in err and "Traceback" not in err
        assert err.splitlines()[-1] == sim_err.splitlines()[-1].replace(" simulate ", " export "), (err, sim_err)


def test_a_replay_from_a_start_frame_plans_the_trajectory_s_frames_after_it(here, plans):
    """`render --from T --start-frame 2` without --frames: the frames from 2 to the trajectory's last (read from
    the file), replayed."""
    from warpfly.trajectory import open_trajectory

    code, _, err = cli("simulate", "--scene", "base.toml", "--seconds", "0.2", "--out", "t.zarr", "-q")
    assert code == 0, err
    n = open_trajectory("t.zarr").frames
    assert n > 3
    render("--from", "t.zarr", "--out", "r.mp4", "--start-frame", "2")
    (p,) = plans
    assert (p.source, p.start_frame, p.frames) == ("replay", 2, n - 2)
