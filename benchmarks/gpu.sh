#!/usr/bin/env bash
# The GPU measurements, in steps, on the GPU machine through what benchmarks/gpu_pack.sh packs (BENCHMARKS.md,
# "Packing an offline GPU machine"): `bash .device/part2/session.sh bash benchmarks/gpu.sh STEP ...`, or
# `bash benchmarks/gpu_session.sh STEP ...`:
#   probe:        benchmarks/gpu_probe.py flight (variants at 1e6, registers), gpu_probe_render.py render (per-part render cost) + CUDA tests
#   occupancy:    the fast-math flight kernel under register caps x block sizes (1e6)
#   quick:        registers of the flight kernels, per-part render cost
#   probe-render: per-part render cost at 1e5, far level merged vs instanced
#   bench:        `warpfly bench --device cuda --json` (everything, default sizes)
#   bench-render: rendering only (RENDER_SIZES, default 1e4,1e5,1e6; T_RENDER seconds)
#   bench-sim:    simulation + behaviours only (SIM_SIZES, default 1e5,1e6,4e6; T_SIM seconds)
#   pipeline:     the full per-frame pipeline at PIPE_SIZES (default 1e6,4e6) and its parts (flight, behaviours + grid); with an older
#                 commit's warpfly package in .device/old/warpfly (OLD=REF bash benchmarks/gpu_pack.sh), the same for it (an A/B in one session)
#   variants:     the flight kernel alone, generic against compiled for the swarm (specialised), caps, lean launch
#   scale:        memory per butterfly (device, host), pipeline substeps/s and 1080p end to end at 1e6 and 1e7
#   specials:     the flight kernel with polynomial or libm/hardware sines, cosines and lift/drag coefficients
#   tests:        the CUDA half of the test suite (TESTS_PATHS: some test files only)
#   overlap:      the next frame's simulation overlapped with this frame's drawing (a timing experiment, 1e6 1080p)
#   poses:        the pose upload's stages at 1e6, 1080p (counting launch, counts, map, writing launch, unmap)
#   ncu-src:      executed instructions per SASS line of the fast-math flight kernel (where a substep's issue slots go)
#   ncu:          Nsight Compute on the fast-math and precise flight kernels (as the stepper picks them) at 1e6 (occupancy, warp stalls, pipes)
#   render:       a 1080p render of 1e5 butterflies through `warpfly render` (sidecar: interop, split, drawn)
#   look:         issue 17's target: 1e5 at 1080p end to end with shadows and motion blur on and off (4 variants in
#                 one process: benchmarks/look_ab.py, the bench scene's overview); with the code before issue 17 in
#                 .device/old/warpfly (OLD=REF gpu_pack.sh, benchmarks/make_old.sh), its default frame too (the before); the CUDA tests of
#                 the look; the default clip and the 1e5 overview through `warpfly render` (sidecars, posters);
#                 a table last (look_table.md). CPU check: LOOK_DEVICE=cpu LOOK_N=300 LOOK_SIZE=160x90 LOOK_FRAMES=3
# e.g. `bash benchmarks/gpu.sh probe bench-render bench-sim`. Logs under $OUT.
set -uo pipefail
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
[ -f /tmp/site/env.sh ] && . /tmp/site/env.sh  # (absent: this machine's own Python, e.g. the CPU check of a step)
if [ -f /tmp/part4/iff.tar.xz ] && [ -d /tmp/site ] && [ ! -d /tmp/site/imageio_ffmpeg ]; then tar xJf /tmp/part4/iff.tar.xz -C /tmp/site; fi
chmod +x /tmp/site/imageio_ffmpeg/binaries/ffmpeg-* 2>/dev/null  # zip extraction drops the exec bit
if command -v nvidia-smi >/dev/null; then
  nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv,noheader | tee "$OUT/gpu.txt"
else echo "no nvidia-smi: $(nproc) CPU cores" | tee "$OUT/gpu.txt"; fi
for step in "${@:-probe}"; do
case "$step" in
probe)
  timeout 200 python3 benchmarks/gpu_probe.py flight 2>&1 | grep -v "^$" | tail -24 | tee "$OUT/probe_flight.txt"
  timeout 100 python3 benchmarks/gpu_probe_render.py render 2>&1 | grep -v "^$" | tail -26 | tee "$OUT/probe_render.txt"
  timeout 200 python3 -m pytest -q tests -p no:cacheprovider -k "cuda" 2>&1 | tail -12 | tee "$OUT/tests.txt"
  ;;
probe-render)  # where a 1e5 frame's draw time goes (far level merged vs instanced)
  timeout ${T_PROBE:-90} python3 benchmarks/gpu_probe_render.py render 2>&1 | grep -v "^$" | tail -26 | tee "$OUT/probe_render.txt"
  ;;
occupancy)  # register caps and block sizes of the flight kernel
  timeout ${T_OCC:-150} python3 benchmarks/gpu_probe.py occupancy 2>&1 | grep -v "^$" | tail -40 | tee "$OUT/occupancy.txt"
  ;;
quick)  # registers, where a 1e5 frame's draw time goes
  timeout ${T_REGS:-60} python3 benchmarks/gpu_probe.py regs 2>&1 | grep -v "^$" | grep -A3 "^kernel" | tee "$OUT/regs.txt"
  timeout ${T_PROBE:-90} python3 benchmarks/gpu_probe_render.py render 2>&1 | grep -v "^$" | tail -26 | tee "$OUT/probe_render.txt"
  ;;
bench)
  timeout 420 python3 -m warpfly.cli bench --device cuda --json ${BENCH_ARGS:-} > "$OUT/bench.json" 2> "$OUT/bench.err"
  python3 -c "import json,sys; from warpfly.bench import format_results; print(format_results(json.load(open('$OUT/bench.json'))))" | tee "$OUT/bench.txt"
  tail -3 "$OUT/bench.err"
  ;;
bench-render)  # rendering only (1e4, 1e5, 1e6), JSON of its own
  timeout ${T_RENDER:-240} python3 -m warpfly.cli bench --device cuda --json --sizes 0 --behaviour-sizes 0 \
    --render-sizes ${RENDER_SIZES:-10000,100000,1000000} > "$OUT/bench_render.json" 2> "$OUT/bench_render.err"
  python3 -c "import json; from warpfly.bench import format_results; print(format_results(json.load(open('$OUT/bench_render.json'))))" | tee "$OUT/bench_render.txt"
  tail -3 "$OUT/bench_render.err"
  ;;
bench-sim)  # simulation and behaviours only
  timeout ${T_SIM:-240} python3 -m warpfly.cli bench --device cuda --json --render-sizes 0 \
    --sizes ${SIM_SIZES:-100000,1000000,4000000} --behaviour-sizes 100000,1000000 > "$OUT/bench_sim.json" 2> "$OUT/bench_sim.err"
  python3 -c "import json; from warpfly.bench import format_results; print(format_results(json.load(open('$OUT/bench_sim.json'))))" | tee "$OUT/bench_sim.txt"
  tail -3 "$OUT/bench_sim.err"
  ;;
pipeline)
  timeout ${T_PIPE:-240} python3 benchmarks/gpu_probe.py pipeline 2>&1 | grep -v "^$" | tail -5 | tee "$OUT/pipeline.txt"
  if [ -d .device/old/warpfly ]; then
    here=$PWD
    (cd /tmp && PYTHONPATH="$here/.device/old:${PYTHONPATH:-}" timeout ${T_PIPE:-240} python3 "$here/benchmarks/gpu_probe.py" pipeline) \
      2>&1 | grep -v "^$" | tail -5 | tee "$OUT/pipeline_old.txt"
  fi
  ;;
variants)  # generic against specialised flight kernels, register caps, lean launch (VARIANT_SIZES, default 1e6,4e6)
  timeout ${T_VAR:-240} python3 benchmarks/gpu_probe.py variants 2>&1 | grep -v "^$" | tail -40 | tee "$OUT/variants.txt"
  ;;
scale)  # memory per butterfly, pipeline and end-to-end 1080p video at SCALE_SIZES (default 1e6,1e7); SCALE_ARGS e.g. --encoder h264_nvenc
  timeout ${T_SCALE:-500} python3 benchmarks/scale.py --sizes ${SCALE_SIZES:-1000000,10000000} --frames ${SCALE_FRAMES:-30} \
    ${SCALE_ARGS:-} --json "$OUT/scale${SCALE_TAG:-}.json" 2>&1 | grep -v "^$" | tail -4 | tee "$OUT/scale${SCALE_TAG:-}.txt"
  ;;
specials)  # polynomials or libm/hardware functions in the flight kernel, fast math and precise
  timeout ${T_SPEC:-240} python3 benchmarks/gpu_probe.py specials 2>&1 | grep -v "^$" | tail -10 | tee "$OUT/specials.txt"
  ;;
ncu)
  sections="--section SpeedOfLight --section Occupancy --section LaunchStats --section WarpStateStats --section SchedulerStats --section ComputeWorkloadAnalysis --section InstructionStats"
  for k in "advance_fast_math" "advance_precise"; do
    timeout ${T_NCU:-200} ncu --clock-control none -k "regex:^${k}" --launch-skip 2 --launch-count 1 $sections \
      python3 benchmarks/gpu_probe.py profile > "$OUT/ncu_${k%%_\[*}.txt" 2>&1
    grep -E "Registers Per|Achieved Occupancy|Theoretical Occupancy|Block Limit Registers|Warp Cycles Per Issued|Issue Slots Busy|Executed Ipc Active|Compute \(SM\) Throughput|Memory Throughput|Duration|Local|Stall|No Eligible|Active Warps Per" "$OUT/ncu_${k%%_\[*}.txt" | head -40
  done
  ;;
ncu-src)  # executed instructions per SASS instruction of the fast-math flight kernel (lineinfo: Python lines), and its cubin
  WARPFLY_LINEINFO=1 timeout ${T_NCU:-200} ncu --clock-control none -k "regex:^advance_fast_math" --launch-skip 2 --launch-count 1 \
    --section SourceCounters --section InstructionStats -f -o "$OUT/ncu_src" python3 benchmarks/gpu_probe.py profile > "$OUT/ncu_src.log" 2>&1
  ncu -i "$OUT/ncu_src.ncu-rep" --page source --csv --print-source sass > "$OUT/ncu_src_sass.csv" 2> "$OUT/ncu_src_sass.err"
  find "${WARP_CACHE_PATH:-$HOME/.cache/warp}" -path "*advance_fast_math*" -name "*.cubin" -newer "$OUT/gpu.txt" -exec cp {} "$OUT/" \;
  tail -3 "$OUT/ncu_src.log"; wc -l "$OUT/ncu_src_sass.csv"; head -c 400 "$OUT/ncu_src_sass.csv"; ls "$OUT"/*.cubin
  for c in "$OUT"/*.cubin; do  # executed instructions by Python line (needs nvdisasm; else run it on the files here)
    python3 benchmarks/sass_lines.py "$c" --ncu "$OUT/ncu_src_sass.csv" --loop 2>&1 | tail -32 | tee "$OUT/ncu_src_lines.txt"
  done
  ;;
overlap)  # the next frame's simulation on a second stream while this frame is drawn (OVERLAP_N, default 1e6; 1080p)
  timeout ${T_OVERLAP:-150} python3 benchmarks/gpu_probe_render.py overlap 2>&1 | grep -v "^$" | tail -8 | tee "$OUT/overlap.txt"
  ;;
poses)  # where the pose upload's time goes at POSES_N (default 1e6), 1080p
  timeout ${T_POSES:-150} python3 benchmarks/gpu_probe_render.py poses 2>&1 | grep -v "^$" | tail -12 | tee "$OUT/poses.txt"
  ;;
tests)
  timeout ${T_TESTS:-300} python3 -m pytest -q ${TESTS_PATHS:-tests} -p no:cacheprovider -k "cuda" 2>&1 | tail -12 | tee "$OUT/tests.txt"
  ;;
look)  # LOOK_DEVICE (cuda), LOOK_N (1e5), LOOK_SIZE (1920x1080), LOOK_FRAMES (120 timed), T_LOOK (s per run)
  ld=${LOOK_DEVICE:-cuda}; ln=${LOOK_N:-100000}; ls=${LOOK_SIZE:-1920x1080}; lf=${LOOK_FRAMES:-120}
  lw=${ls%x*}; lh=${ls#*x}
  timeout ${T_LOOK:-300} python3 benchmarks/look_ab.py --device $ld --n $ln --size $ls --frames $lf \
    --json "$OUT/look_ab.json" 2>&1 | grep -v "^Warp\|^Module" | tee "$OUT/look_ab.txt"
  if [ -d .device/old/warpfly ]; then  # the code before issue 17 (benchmarks/make_old.sh), same machine and call
    here=$PWD
    (cd /tmp && PYTHONPATH="$here/.device/old:${PYTHONPATH:-}" timeout ${T_LOOK:-300} python3 "$here/benchmarks/look_ab.py" \
      --device $ld --n $ln --size $ls --frames $lf --json "$OUT/look_ab_old.json") 2>&1 | grep -v "^Warp\|^Module" \
      | tee "$OUT/look_ab_old.txt"
  fi
  if [ "$ld" != cpu ]; then
    timeout ${T_TESTS:-300} python3 -m pytest -q tests/test_render.py tests/test_render_look.py -p no:cacheprovider \
      -k "cuda" 2>&1 | tail -6 | tee "$OUT/tests_look.txt"
  fi
  # the default clip (flyby) and the N overview through `warpfly render`: sidecars (time per stage) and posters
  (cd "$OUT" && timeout ${T_LOOK:-300} python3 -m warpfly.cli render --device $ld --width $lw --height $lh \
    --frames $lf -q --out "$OUT/meadow.mp4" && timeout ${T_LOOK:-300} python3 -m warpfly.cli render --device $ld \
    --butterflies $ln --camera orbit --width $lw --height $lh --fps 60 --frames $lf -q --out "$OUT/swarm_look.mp4") 2>&1 | tail -3
  rm -f "$OUT/meadow.mp4" "$OUT/swarm_look.mp4"  # (their sidecars and posters, meadow.png and swarm_look.png, stay)
  python3 benchmarks/look_ab.py --table "$OUT"/look_ab.json $( [ -f "$OUT/look_ab_old.json" ] && echo "$OUT/look_ab_old.json" ) \
    --sidecars "$OUT/meadow.json" "$OUT/swarm_look.json" | tee "$OUT/look_table.md"
  ;;
render)
  (cd "$OUT" && timeout 150 python3 -m warpfly.cli render --device cuda --butterflies 100000 --width 1920 --height 1080 \
    --fps 60 --frames 240 -q --out "$OUT/swarm1e5.mp4" 2>&1 | tail -3)
  python3 -c "import json; m=json.load(open('$OUT/swarm1e5.json')); print({k: m[k] for k in ('gl_renderer','pose_upload','pose_upload_note','detail','ms_per_frame','drawn_last_frame','device')})" | tee "$OUT/render.txt"
  python3 -c "
import imageio_ffmpeg, numpy as np
from PIL import Image
g = imageio_ffmpeg.read_frames('$OUT/swarm1e5.mp4'); m = next(g); w, h = m['size']
n = 0
for f in g:
    n += 1
    last = f
Image.fromarray(np.frombuffer(last, np.uint8).reshape(h, w, 3)).save('$OUT/swarm1e5_last.png')
print('decoded', n, 'frames', m['codec'], m['pix_fmt'], m['size'])" | tee -a "$OUT/render.txt"
  rm -f "$OUT/swarm1e5.mp4"
  ;;
esac
done
