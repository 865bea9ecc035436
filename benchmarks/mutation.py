"""Mutation testing of kernels/ and warpfly/: small plausible bugs planted one at a time in a copy of the source
tree, and the tests that cover the module run against each; a mutant is killed when a test fails.

    python benchmarks/mutation.py planted                 # the bugs issue 15 planted (each must be caught)
    python benchmarks/mutation.py random --per-module 4   # seeded random mutants per module, a score per module
    python benchmarks/mutation.py random --out random-2   # records in mutation-random-2.json (default: mutation-random.json)
    python benchmarks/mutation.py rescore [--run NAME]    # a run's survivors against the tests as they are now
    python benchmarks/mutation.py report [--now] [--run NAME]  # the table of a run (--now: rescored)

Random mutants change one token: a comparison (< <= > >= == !=), an arithmetic operator (+ - * /), and/or, a
number (n -> n + 1, x -> 1.1 x, 0 <-> 1), True/False; mutants that do not compile are drawn again. The copy is
put first on PYTHONPATH (warpfly/ with kernels/ and scenes/ inside it, as installed), so the tests import it;
Warp compiles a mutated kernel module on its own (its cache is keyed by the source). Results go to
benchmarks/results/mutation-*.json; a mutant whose tests run past --timeout counts as killed (a hang is caught).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

# the tests that cover each module (run with -x: the first failure kills the mutant); slow experiment tests left
# out (tests/test_experiments.py takes minutes: its modules are covered by the others)
TESTS = {
    "kernels/flight.py": ["test_flight.py", "test_oracle.py", "test_control.py", "test_safety.py::test_position_blow_up_is_caught_with_its_substep_time"],
    "kernels/control.py": ["test_control.py", "test_strength.py", "test_oracle.py"],
    "kernels/kinematics.py": ["test_flight.py", "test_control.py"],
    "kernels/aero.py": ["test_coefficients.py", "test_strength.py", "test_flight.py", "test_oracle.py"],
    "kernels/special.py": ["test_special.py", "test_flight.py"],
    "kernels/behaviour.py": ["test_behaviour_meaning.py", "test_behaviour.py", "test_strength.py"],
    "kernels/grid.py": ["test_grid.py", "test_behaviour.py"],
    "kernels/poses.py": ["test_camera_meaning.py", "test_strength.py", "test_render.py",
                         "test_render_look.py::test_motion_blur_covers_the_swept_area"],
    "kernels/splat.py": ["test_splat_meaning.py", "test_render.py"],
    "warpfly/io.py": ["test_io_meaning.py", "test_safety.py", "test_safety_signals.py", "test_fuzz.py::test_png_folder_accepted_only_if_empty_or_ours"],
    "warpfly/video.py": ["test_video_meaning.py", "test_encoder.py", "test_safety.py", "test_fuzz.py::test_mp4_reader_refuses_garbage_with_a_value_error", "test_fuzz.py::test_png_folder_accepted_only_if_empty_or_ours"],
    "warpfly/mp4.py": ["test_fuzz.py::test_mp4_reader_refuses_garbage_with_a_value_error", "test_encoder.py", "test_outputs_registry.py", "test_mp4_meaning.py"],
    "warpfly/sinks.py": ["test_outputs_registry.py"],
    "warpfly/scene.py": ["test_scene_bounds.py", "test_scene.py", "test_strength.py", "test_safety.py", "test_safety_signals.py", "test_safety_messages.py", "test_fuzz.py", "test_fuzz_damage.py"],
    "warpfly/scene_schema.py": ["test_scene_bounds.py", "test_scene.py",
                                "test_strength.py::test_flowers_inside_the_world_to_the_centimetre",
                                "test_safety_messages.py::test_bad_scenes_are_one_line_errors",
                                "test_fuzz.py::test_a_mutated_scene_loads_sane_or_is_refused_naming_a_field"],
    "warpfly/options.py": ["test_options_meaning.py", "test_cli.py", "test_layout.py", "test_safety_messages.py::test_bad_options_are_one_line_errors",
                           "test_fuzz.py::test_a_fuzzed_simulation_succeeds_or_exits_2"],
    "warpfly/guard.py": ["test_guard.py"],
    "warpfly/species.py": ["test_species.py", "test_scene.py"],
    "warpfly/coefficients.py": ["test_coefficients.py", "test_oracle.py"],
    "warpfly/cli/__init__.py": ["test_cli.py", "test_safety.py", "test_safety_signals.py", "test_safety_messages.py", "test_fuzz.py", "test_fuzz_damage.py"],
    "warpfly/cli/runs.py": ["test_cli.py", "test_safety.py", "test_safety_signals.py", "test_safety_messages.py", "test_fuzz.py", "test_fuzz_damage.py"],
    "warpfly/trajectory_fields.py": ["test_trajectory_enums.py", "test_trajectory_meaning.py", "test_trajectory.py", "test_guard.py", "test_safety.py::test_failed_writes_of_npz_and_png_are_one_line_errors", "test_safety.py::test_a_failed_folder_publish_puts_the_older_trajectory_back", "test_safety_signals.py::test_sigterm_while_the_npz_is_written", "test_safety_signals.py::test_sigterm_during_a_streamed_trajectory_or_export"],
    "warpfly/trajectory_writer.py": ["test_trajectory_meaning.py", "test_trajectory.py", "test_guard.py", "test_safety.py::test_failed_writes_of_npz_and_png_are_one_line_errors", "test_safety.py::test_a_failed_folder_publish_puts_the_older_trajectory_back", "test_safety_signals.py::test_sigterm_while_the_npz_is_written", "test_safety_signals.py::test_sigterm_during_a_streamed_trajectory_or_export", "test_resume_partial.py"],
    "warpfly/trajectory_reader.py": ["test_trajectory_enums.py", "test_trajectory_meaning.py", "test_trajectory.py", "test_guard.py", "test_safety.py::test_failed_writes_of_npz_and_png_are_one_line_errors", "test_safety.py::test_a_failed_folder_publish_puts_the_older_trajectory_back", "test_safety_signals.py::test_sigterm_while_the_npz_is_written", "test_safety_signals.py::test_sigterm_during_a_streamed_trajectory_or_export"],
    # merged from main (not in the first random run, which predates the merge)
    "warpfly/record.py": ["test_trajectory.py", "test_checkpoint.py", "test_trajectory_meaning.py::test_a_run_interrupted_twice_and_resumed_twice_equals_an_uninterrupted_one", "test_safety_signals.py::test_sigterm_during_a_streamed_trajectory_or_export", "test_resume_partial.py"],
    "warpfly/checkpoint.py": ["test_checkpoint.py", "test_untrusted.py", "test_trajectory_meaning.py::test_a_run_interrupted_twice_and_resumed_twice_equals_an_uninterrupted_one"],
    "warpfly/checkpoint_structs.py": ["test_checkpoint.py", "test_untrusted.py", "test_trajectory_meaning.py::test_a_run_interrupted_twice_and_resumed_twice_equals_an_uninterrupted_one"],
    "warpfly/checkpoint_meta.py": ["test_checkpoint.py", "test_untrusted.py", "test_trajectory_meaning.py::test_a_run_interrupted_twice_and_resumed_twice_equals_an_uninterrupted_one"],
    "warpfly/export.py": ["test_export_meaning.py", "test_export.py"],
    # issue 28: the meaning tests (independent checks of what each output holds) and the modules they cover
    "warpfly/sweep.py": ["test_sweep_meaning.py", "test_sweep.py", "test_sweep_state.py"],
    "warpfly/sweep_output.py": ["test_sweep_meaning.py", "test_sweep.py", "test_sweep_state.py"],
    "warpfly/tune.py": ["test_tune_meaning.py", "test_tune.py"],
    "warpfly/objective.py": ["test_objective_meaning.py", "test_tune.py", "test_tune_meaning.py"],
    "warpfly/replay.py": ["test_trajectory_meaning.py", "test_replay.py"],
    "warpfly/chunked.py": ["test_chunked_meaning.py", "test_chunked.py", "test_safety.py", "test_safety_signals.py", "test_safety_messages.py"],
    "warpfly/render/resumable.py": ["test_replay.py", "test_safety.py", "test_safety_signals.py", "test_safety_messages.py"],
    "warpfly/world.py": ["test_world_meaning.py", "test_behaviour.py", "test_behaviour_meaning.py", "test_safety.py::test_a_world_bounds_its_butterflies", "test_safety.py::test_butterflies_fewer_than_species", "test_bench.py::test_cpu_thread_split_is_exact"],
    "warpfly/behaviour.py": ["test_world_meaning.py", "test_behaviour.py", "test_strength.py"],
    # (the safety tests' CLI runs that do not reach the module left out: a surviving mutant ran past 300 s here)
    "warpfly/sim/stepper.py": ["test_flight.py", "test_bench.py::test_cpu_thread_split_is_exact",
                               "test_bench.py::test_fused_per_substep_and_graph_agree",
                               "test_safety.py::test_position_blow_up_is_caught_with_its_substep_time",
                               "test_safety_messages.py::test_custom_species_blow_up_names_the_species"],
    "warpfly/sim/state.py": ["test_sim_meaning.py", "test_flight.py", "test_control.py",
                             "test_safety.py::test_start_positions_that_overflow_float32_are_refused"],
    "warpfly/sim/control.py": ["test_sim_meaning.py", "test_flight.py", "test_control.py", "test_oracle.py"],
    "warpfly/sim/model.py": ["test_sim_meaning.py", "test_flight.py", "test_safety.py::test_position_blow_up_is_caught_with_its_substep_time",
                             "test_safety_messages.py::test_custom_species_blow_up_names_the_species"],
    "warpfly/render/camera.py": ["test_camera_meaning.py", "test_render.py", "test_strength.py"],
    "warpfly/render/instances.py": ["test_render.py", "test_frames.py", "test_render_perch.py", "test_render_petals.py", "test_render_wings.py"],
    "warpfly/render/poses.py": ["test_render.py", "test_camera_meaning.py", "test_render_perch.py", "test_strength.py::test_instance_matrices_match_the_flight_models_geometry", "test_strength.py::test_culling_at_the_frustums_edge"],
    "warpfly/render/job.py": ["test_render.py", "test_safety.py", "test_safety_signals.py", "test_safety_messages.py", "test_sidecar_meaning.py", "test_render_look.py::test_a_window_s_poster_is_its_best_frame_by_the_clip_s_number", "test_render_look.py::test_a_small_frame_s_preview_tiles_are_the_smallest_frame"],
    "warpfly/reference.py": ["test_flight.py", "test_oracle.py"],
    # issue 28, the second random run: every other module of warpfly/ and kernels/
    "kernels/__init__.py": ["test_flight.py", "test_behaviour.py"],
    "kernels/types.py": ["test_trajectory_enums.py", "test_flight.py", "test_oracle.py", "test_control.py", "test_behaviour.py", "test_checkpoint.py"],
    "kernels/targets.py": ["test_course_meaning.py", "test_tune_meaning.py", "test_tune.py"],
    "kernels/export.py": ["test_export_meaning.py", "test_export.py"],
    "kernels/flight_fast.py": ["test_flight.py", "test_bench.py"],
    # split out or added after the second run's snapshot (not in a run yet)
    "kernels/contacts.py": ["test_oracle.py", "test_flight.py", "test_safety.py::test_a_world_bounds_its_butterflies"],
    "warpfly/outputs.py": ["test_outputs_registry.py", "test_safety.py", "test_untrusted.py"],
    "warpfly/__init__.py": ["test_first_minutes.py", "test_api_docs.py", "test_flight.py", "test_progress_runtime_meaning.py"],
    "warpfly/sim/__init__.py": ["test_flight.py", "test_api_docs.py"],
    "warpfly/trajectory.py": ["test_trajectory_meaning.py", "test_trajectory.py", "test_api_docs.py"],
    "warpfly/course.py": ["test_course_meaning.py", "test_tune_meaning.py", "test_tune.py"],
    "warpfly/limits.py": ["test_limits_meaning.py", "test_scene.py", "test_fuzz.py", "test_untrusted.py", "test_cli.py", "test_safety_messages.py"],
    "warpfly/progress.py": ["test_progress_runtime_meaning.py", "test_first_minutes.py", "test_safety.py"],
    "warpfly/runtime.py": ["test_progress_runtime_meaning.py", "test_first_minutes.py", "test_api_docs.py", "test_safety_messages.py"],
    "warpfly/signals.py": ["test_signals_meaning.py", "test_safety_signals.py", "test_sweep_state.py", "test_signals_deferred.py"],
    "warpfly/swarm.py": ["test_sim_meaning.py", "test_flight.py", "test_control.py", "test_guard.py", "test_strength.py", "test_peer.py"],
    "warpfly/experiments.py": ["test_experiments_meaning.py", "test_strength.py", "test_tune_meaning.py", "test_calibration_docs.py",
                               "test_experiments.py::test_fixed_protocol_row_a_stays_exactly_still_with_the_paper_body",
                               "test_experiments.py::test_experiment_command_options"],
    "warpfly/peer.py": ["test_peer_meaning.py", "test_peer.py"],
    "warpfly/flower_layout.py": ["test_flower_layout_meaning.py", "test_flower_layout.py", "test_scene.py"],
    "warpfly/bench.py": ["test_bench_meaning.py", "test_bench_swarm_meaning.py", "test_bench.py"],
    "warpfly/cluster.py": ["test_cluster.py"],
    "warpfly/scenedoc.py": ["test_scenedoc.py", "test_scene_bounds.py"],
    "warpfly/errors.py": ["test_safety_messages.py", "test_safety_signals.py", "test_cli.py", "test_safety.py"],
    # modules other work was changing when the second run was made (not in it yet)
    "warpfly/cli/__main__.py": ["test_cli.py", "test_packaging.py"],
    "warpfly/cli/science.py": ["test_cli.py", "test_tune.py", "test_experiments.py::test_experiment_command_options"],
    "warpfly/cli/tools.py": ["test_cli.py", "test_first_minutes.py", "test_scenedoc.py"],
    "warpfly/render/__init__.py": ["test_render.py", "test_api_docs.py"],
    "warpfly/render/gl.py": ["test_render_gl.py", "test_render.py", "test_render_wings.py", "test_frames.py"],
    "warpfly/render/look.py": ["test_render_look.py", "test_render_wings.py", "test_render_grass_colour.py", "test_render_occlusion.py", "test_export_meaning.py", "test_docs_constants.py"],
    "warpfly/render/renderer.py": ["test_render.py", "test_render_gl.py", "test_frames.py", "test_scene_render_switches.py", "test_render_blur.py::test_the_sidecar_says_how_many_poses_a_wing_takes", "test_shadow_meaning.py"],
    "warpfly/render/scenery.py": ["test_render_look.py", "test_render.py", "test_render_meadow.py", "test_render_terrain.py", "test_scene_render_switches.py", "test_render_treeline.py", "test_render_contact.py", "test_shadow_meaning.py"],
    "warpfly/render/settings.py": ["test_render.py", "test_render_blur.py", "test_scene.py", "test_scene_render_switches.py", "test_render_grass.py::test_the_grass_grows_over_the_flower_field"],
    "warpfly/render/splat.py": ["test_splat_meaning.py", "test_render.py", "test_render_wings.py", "test_sidecar_meaning.py::test_the_stage_times_are_parts_of_the_wall_time"],
    "warpfly/assets/__init__.py": ["test_render.py"],
    "warpfly/assets/butterflies.py": ["test_assets_meaning.py", "test_render_wings.py", "test_render.py", "test_export_meaning.py"],
    "warpfly/assets/common.py": ["test_assets_meaning.py", "test_render.py", "test_export_meaning.py", "test_render_contact.py"],
    "warpfly/assets/flower_kinds.py": ["test_assets_meaning.py", "test_render_petals.py", "test_render.py", "test_scene.py"],
    "warpfly/assets/flowers.py": ["test_assets_meaning.py", "test_render.py", "test_export_meaning.py", "test_render_petals_smooth.py", "test_render_contact.py"],
    "warpfly/assets/scenery.py": ["test_render_look.py", "test_render.py", "test_render_meadow.py", "test_render_treeline.py", "test_export_scenery.py"],
    "warpfly/export/__init__.py": ["test_export_meaning.py", "test_export.py", "test_export_perch.py"],
    "warpfly/export/glb.py": ["test_export_meaning.py", "test_export.py", "test_export_perch.py", "test_export_agreement.py", "test_export_scenery.py"],
    "warpfly/export/look.py": ["test_export_meaning.py", "test_export.py", "test_export_perch.py", "test_export_agreement.py", "test_export_images.py", "test_export_scenery.py"],
    "warpfly/export/parts.py": ["test_export_meaning.py", "test_export.py", "test_export_perch.py", "test_export_scenery.py"],
    "warpfly/export/usd.py": ["test_export_meaning.py", "test_export.py", "test_export_perch.py", "test_export_agreement.py", "test_sidecar_meaning.py::test_an_export_s_progress_counts_its_frames", "test_export_scenery.py"],
    "warpfly/blender/__init__.py": ["test_blender.py"],
    "warpfly/blender/job.py": ["test_blender.py"],
    "warpfly/assets/terrain.py": ["test_render_terrain.py", "test_render_meadow.py", "test_export_meaning.py", "test_export_scenery.py", "test_render_treeline.py"],
    "warpfly/plan.py": ["test_plan.py", "test_options_meaning.py", "test_chunked_meaning.py", "test_replay.py", "test_first_minutes.py"],
    "warpfly/render/occlusion.py": ["test_render_occlusion.py", "test_render_look.py", "test_render_contact.py"],
    "warpfly/render/plants.py": ["test_render_plants.py", "test_render_grass.py", "test_render_grass_colour.py", "test_render_perch.py", "test_export_perch.py", "test_render_meadow.py"],
    "kernels/perch.py": ["test_render_perch.py", "test_export_perch.py", "test_behaviour_meaning.py"],
    "kernels/transforms.py": ["test_render_plants.py", "test_export_perch.py", "test_export.py", "test_strength.py::test_instance_matrices_match_the_flight_models_geometry"],
    "warpfly/blender/stage.py": ["test_blender.py"],
}


def stage(src: Path, dest: Path) -> Path:
    """The tree as installed (warpfly/ with kernels/ and scenes/ in it) under ``dest``; returns the folder to put
    on PYTHONPATH."""
    pkg = dest / "pkg"
    shutil.copytree(src / "warpfly", pkg / "warpfly", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(src / "kernels", pkg / "warpfly" / "kernels", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(src / "scenes", pkg / "warpfly" / "scenes", ignore=shutil.ignore_patterns("__pycache__"))
    return pkg


def staged_path(pkg: Path, module: str) -> Path:
    """Where ``kernels/x.py`` / ``warpfly/x.py`` lives in the staged tree."""
    top, _, rest = module.partition("/")
    return pkg / "warpfly" / ("kernels/" + rest if top == "kernels" else rest)


def run_tests(pkg: Path, tests: list[str], timeout: float, extra: tuple = ()) -> tuple[str, float, str]:
    """('killed' | 'survived' | 'timeout', seconds, the first failure's line), run outside the repository (so
    that the staged copy, not the checkout, is what ``import warpfly`` finds)."""
    paths = [str(pkg), *filter(None, [os.environ.get("PYTHONPATH")])]  # (first; a packed machine's site after it)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths), "PYTHONDONTWRITEBYTECODE": "1"}
    where = subprocess.run([sys.executable, "-c", "import warpfly.kernels.flight as f; print(f.__file__)"],
                           cwd=pkg.parent, env=env, capture_output=True, text=True).stdout.strip()
    if not where.startswith(str(pkg)):
        raise RuntimeError(f"the tests would import {where!r}, not the mutated copy under {pkg}")
    args = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *[str(ROOT / "tests" / t) for t in tests],
            *extra]  # (extra: pytest's own arguments, e.g. -k cuda)
    t0 = time.monotonic()
    try:
        r = subprocess.run(args, cwd=pkg.parent, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.monotonic() - t0, ""
    failed = [ln for ln in r.stdout.splitlines() if ln.startswith(("FAILED", "ERROR"))]
    return ("survived" if r.returncode == 0 else "killed"), time.monotonic() - t0, (failed[0] if failed else
                                                                                   r.stdout.strip()[-200:])


# ---------------------------------------------------------------------- the bugs issue 15 planted
def refit_dickinson(pkg: Path) -> None:
    """After a Dickinson constant changed: its polynomials refit (what a careful author would do)."""
    code = ("import re, warpfly.coefficients as c\n"
            f"p = {str(staged_path(pkg, 'kernels/aero.py'))!r}\n"
            "s = open(p).read()\n"
            "for k, v in c.fit_dickinson1999().items():\n"
            "    s = re.sub(rf'DICKINSON1999_{k} = \\(.*?\\)\\n', f'DICKINSON1999_{k} = {tuple(float(x) for x in v)}\\n', s, flags=re.S)\n"
            "open(p, 'w').write(s)\n")
    subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(pkg)}, cwd=pkg.parent,
                   check=True, capture_output=True)


PLANTED = [  # (name, module, old, new): the 12 of issue 15 that survived the suite before
    ("ground contact keeps the downward velocity", "kernels/flight.py",
     "        if u[2] < 0.0:\n            u = wp.vec3(u[0], u[1], 0.0)", "        if False:\n            u = wp.vec3(u[0], u[1], 0.0)"),
    ("climb / descend thresholds moved by 3 degrees", "kernels/control.py",
     "    if psi_v > sp.psi_up:\n        mode = int(Mode.CLIMB)\n    elif psi_v < sp.psi_down:",
     "    if psi_v > sp.psi_up + 0.05:\n        mode = int(Mode.CLIMB)\n    elif psi_v < sp.psi_down - 0.05:"),
    ("a shared Dickinson constant changed, the polynomials refit", "kernels/aero.py",
     "DICKINSON1999_CL = (0.225, 1.58, 2.13, 7.20)", "DICKINSON1999_CL = (0.225, 1.58, 2.13, 7.50)"),
    ("flower capacity off by one", "kernels/behaviour.py",
     "        if old < fl.capacity[f]:", "        if old <= fl.capacity[f]:"),
    ("separation reversed", "kernels/behaviour.py",
     "        away = (p - state.pos[nearest])", "        away = (state.pos[nearest] - p)"),
    ("separation switched off", "kernels/behaviour.py",
     "nearest_d < SEPARATION_RANGE * prm.separation", "nearest_d < 0.0 * prm.separation"),
    ("explicit-flower bound loosened", "warpfly/scene.py",
     "if abs(x) > sx / 2 or abs(y) > sy / 2:", "if abs(x) > sx or abs(y) > sy:"),
    ("flower-area bound loosened", "warpfly/scene.py",
     "if abs(ax) > sx or abs(ay) > sy:", "if abs(ax) > 2 * sx or abs(ay) > 2 * sy:"),
    ("atomic_output leaves its temp file", "warpfly/io.py",
     "        publish(tmp, path)\n    finally:\n        remove(tmp)", "        publish(tmp, path)\n    finally:\n        pass"),
    ("body pitch sign in the instance matrices", "kernels/poses.py",
     "    body = translate(p) * rot_z(yaw) * rot_y(-pitch)", "    body = translate(p) * rot_z(yaw) * rot_y(pitch)"),
    ("right wing not mirrored in the instance matrices", "kernels/poses.py",
     "rot_x(-phi) * rot_y(-beta)", "rot_x(phi) * rot_y(-beta)"),
    ("frustum planes not normalised", "warpfly/render/camera.py",
     "    planes /= np.linalg.norm(planes[:, :3], axis=1, keepdims=True)\n", ""),
]


def planted(args) -> list[dict]:
    out = []
    for name, module, old, new in PLANTED:
        if args.only and not any(o in name for o in args.only):
            continue
        with tempfile.TemporaryDirectory(prefix="warpfly-mutant-") as d:
            pkg = stage(ROOT, Path(d))
            f = staged_path(pkg, module)
            text = f.read_text()
            if text.count(old) != 1:
                out.append({"name": name, "module": module, "result": "not applied (the code changed)"})
                print(f"{name}: NOT APPLIED", flush=True)
                continue
            f.write_text(text.replace(old, new))
            if "Dickinson" in name:
                refit_dickinson(pkg)
            result, secs, why = run_tests(pkg, TESTS[module], args.timeout)
            out.append({"name": name, "module": module, "result": result, "seconds": round(secs, 1), "first_failure": why})
            print(f"{name}: {result} ({secs:.0f} s) {why}", flush=True)
    return out


# ---------------------------------------------------------------------- random one-token mutants
SWAPS = {"<": "<=", "<=": "<", ">": ">=", ">=": ">", "==": "!=", "!=": "==", "+": "-", "-": "+", "*": "/", "/": "*",
         "and": "or", "or": "and", "True": "False", "False": "True"}


def candidates(source: str) -> list[tuple[int, int, int, str, str]]:
    """(line, start col, end col, old, new) for every mutable token outside strings, comments and docstrings."""
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        (line, c0), (_, c1), text = tok.start, tok.end, tok.string
        if tok.type == tokenize.OP and text in SWAPS:
            out.append((line, c0, c1, text, SWAPS[text]))
        elif tok.type == tokenize.NAME and text in SWAPS:
            out.append((line, c0, c1, text, SWAPS[text]))
        elif tok.type == tokenize.NUMBER and re.fullmatch(r"\d+(\.\d*)?([eE][-+]?\d+)?", text):
            value = float(text)
            new = ("1" if value == 0 else "0") if value in (0, 1) else (
                str(int(value) + 1) if text.isdigit() else repr(value * 1.1))
            out.append((line, c0, c1, text, new))
    return out


def mutate(source: str, cand) -> str:
    line, c0, c1, _, new = cand
    lines = source.splitlines(keepends=True)
    lines[line - 1] = lines[line - 1][:c0] + new + lines[line - 1][c1:]
    return "".join(lines)


def pick(seed: int, per_module: int, modules: list[str]):
    """The seeded draw: (module, source, [(candidate, mutant source), ...]) per module, in order."""
    rng = random.Random(seed)
    for module in modules:
        source = (ROOT / module).read_text()
        cands = candidates(source)
        rng.shuffle(cands)
        picked = []
        for cand in cands:
            if len(picked) == per_module:
                break
            mutant = mutate(source, cand)
            try:
                compile(mutant, module, "exec")
            except SyntaxError:
                continue
            picked.append((cand, mutant))
        yield module, source, picked


def random_run(args) -> list[dict]:
    modules = args.modules or list(TESTS)
    out = []
    for module, source, picked in pick(args.seed, args.per_module, modules):
        for cand, mutant in picked:
            with tempfile.TemporaryDirectory(prefix="warpfly-mutant-") as d:
                pkg = stage(ROOT, Path(d))
                staged_path(pkg, module).write_text(mutant)
                result, secs, why = run_tests(pkg, TESTS[module], args.timeout)
            line = source.splitlines()[cand[0] - 1].strip()
            rec = {"module": module, "line": cand[0], "col": cand[1], "old": cand[3], "new": cand[4], "code": line[:120],
                   "result": result, "seconds": round(secs, 1), "first_failure": why}
            out.append(rec)
            if args.save_each:  # the records so far, in case the run is stopped
                args.save_each(out)
            print(f"{module}:{cand[0]} {cand[3]!r}->{cand[4]!r}: {result} ({secs:.0f} s)  {line[:80]}", flush=True)
    return out


def rescore(args) -> None:
    """The last random run's survivors (and timeouts) drawn again (same seed, modules, tree) and run against the
    tests as they are now: the tests written for them since; the records go to the run's file (mutation-RUN.json),
    under ``rescore``."""
    path = RESULTS / f"mutation-{args.run}.json"
    run = json.loads(path.read_text())
    argv = run["command"].split()
    ap = argparse.ArgumentParser()
    ap.add_argument("--per-module", type=int, default=4)
    ap.add_argument("--seed", type=int, default=15)
    ap.add_argument("--modules", nargs="*")
    ap.add_argument("--timeout", type=float, default=900)
    a, _ = ap.parse_known_args(argv[2:])
    modules = list(dict.fromkeys(r["module"] for r in run["mutants"]))
    left = [r for r in run["mutants"] if r["result"] != "killed"]
    out = []
    t0 = time.time()
    for module, source, picked in pick(a.seed, a.per_module, modules):
        for cand, mutant in picked:
            mine = [r for r in left if (r["module"], r["line"], r["old"], r["new"]) == (module, cand[0], cand[3], cand[4])
                    and r.get("col", cand[1]) == cand[1]]
            if not mine:
                continue
            left.remove(mine[0])
            with tempfile.TemporaryDirectory(prefix="warpfly-mutant-") as d:
                pkg = stage(ROOT, Path(d))
                staged_path(pkg, module).write_text(mutant)
                result, secs, why = run_tests(pkg, TESTS[module], args.timeout)
            rec = {**mine[0], "col": cand[1], "result": result, "seconds": round(secs, 1), "first_failure": why,
                   "first_result": mine[0]["result"]}
            out.append(rec)
            print(f"{module}:{cand[0]}:{cand[1]} {cand[3]!r}->{cand[4]!r}: {result} ({secs:.0f} s)", flush=True)
    run["rescore"] = {"date": time.strftime("%Y-%m-%d %H:%M"), "wall_s": round(time.time() - t0),
                      "not_drawn_again": left, "mutants": out}
    path.write_text(json.dumps(run, indent=1) + "\n")


def now_scores(run: dict) -> list[dict]:
    """The run's records with the rescored survivors' results in place."""
    new = {(r["module"], r["line"], r["old"], r["new"], r["code"]): r for r in run.get("rescore", {}).get("mutants", [])}
    return [new.get((r["module"], r["line"], r["old"], r["new"], r["code"]), r) for r in run["mutants"]]


def table(results: list[dict]) -> str:
    """Per module: mutants, killed, timeouts (tests ran past --timeout: a hang caught, or on a loaded machine a
    slow run that might have survived), survived, and the score both ways."""
    by = {}
    for r in results:
        by.setdefault(r["module"], []).append(r)
    rows = ["| module | mutants | killed | timeout | survived | score (timeouts killed / survived) |",
            "|---|---|---|---|---|---|"]
    tk = tt = total = 0
    for module, rs in by.items():
        k = sum(r["result"] == "killed" for r in rs)
        t = sum(r["result"] == "timeout" for r in rs)
        tk, tt, total = tk + k, tt + t, total + len(rs)
        rows.append(f"| {module} | {len(rs)} | {k} | {t} | {len(rs) - k - t} | "
                    f"{100 * (k + t) / len(rs):.0f} % / {100 * k / len(rs):.0f} % |")
    rows.append(f"| **all** | {total} | {tk} | {tt} | {total - tk - tt} | "
                f"{100 * (tk + tt) / max(total, 1):.0f} % / {100 * tk / max(total, 1):.0f} % |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("planted")
    p.add_argument("--timeout", type=float, default=900)
    p.add_argument("--only", nargs="*", help="rerun only the planted bugs whose names contain one of these words "
                   "(their records in mutation-planted.json are replaced, the others kept)")
    r = sub.add_parser("random")
    r.add_argument("--per-module", type=int, default=4)
    r.add_argument("--seed", type=int, default=15)
    r.add_argument("--modules", nargs="*")
    r.add_argument("--timeout", type=float, default=900)
    r.add_argument("--out", default="random", help="the run's name: its records go to mutation-NAME.json (default "
                   "random; the second run of issue 28 is random-2)")
    rs = sub.add_parser("rescore", help="the last random run's survivors against the tests as they are now")
    rs.add_argument("--timeout", type=float, default=900)
    rs.add_argument("--run", default="random", help="which run: mutation-RUN.json")
    rp = sub.add_parser("report")
    rp.add_argument("--run", default="random", help="which run: mutation-RUN.json")
    rp.add_argument("--now", action="store_true", help="with the rescored survivors' results in place (`rescore`); "
                    "the run's own table is what benchmarks/reliability_doc.py writes into docs/reliability.md")
    args = ap.parse_args()
    RESULTS.mkdir(parents=True, exist_ok=True)
    if args.cmd == "report":
        run = json.loads((RESULTS / f"mutation-{args.run}.json").read_text())
        print(table(now_scores(run) if args.now else run["mutants"]))
        return
    if args.cmd == "rescore":
        rescore(args)
        return
    t0 = time.time()
    args.save_each = None
    if args.cmd == "random":  # written after every mutant (a run stopped by hand keeps what it measured)
        def save_each(done):
            (RESULTS / f"mutation-{args.out}.json").write_text(json.dumps(
                {"command": " ".join(sys.argv), "date": time.strftime("%Y-%m-%d %H:%M"), "cpus": os.cpu_count(),
                 "wall_s": round(time.time() - t0), "partial": True, "mutants": done}, indent=1) + "\n")
        args.save_each = save_each
    results = planted(args) if args.cmd == "planted" else random_run(args)
    doc = {"command": " ".join(sys.argv), "date": time.strftime("%Y-%m-%d %H:%M"), "cpus": os.cpu_count(),
           "wall_s": round(time.time() - t0), "mutants": results}
    if args.cmd == "planted" and args.only:  # a partial rerun: merged into the full run's records
        full = json.loads((RESULTS / "mutation-planted.json").read_text())
        new = {r["name"]: r for r in results}
        full["mutants"] = [new.pop(r["name"], r) for r in full["mutants"]] + list(new.values())
        full["reruns"] = full.get("reruns", []) + [{"command": doc["command"], "date": doc["date"],
                                                    "wall_s": doc["wall_s"], "names": [r["name"] for r in results]}]
        doc = full
    (RESULTS / f"mutation-{args.out if args.cmd == 'random' else args.cmd}.json").write_text(json.dumps(doc, indent=1) + "\n")
    if args.cmd == "random":
        print(table(results))


if __name__ == "__main__":
    main()
