#!/usr/bin/env bash
# The GPU measurement, in one script (run on the GPU machine after .device/part2/assemble.sh; see ../shared/GPU.md):
# CUDA test suite, `warpfly bench --device cuda`, and a 1080p render of 1e5 butterflies. Logs under $OUT.
set -uo pipefail
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
. /tmp/site/env.sh
if [ -f .device/part3/iff.tar.xz ] && [ ! -d /tmp/site/imageio_ffmpeg ]; then tar xJf .device/part3/iff.tar.xz -C /tmp/site; fi
chmod +x /tmp/site/imageio_ffmpeg/binaries/ffmpeg-* 2>/dev/null  # zip extraction drops the exec bit
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm --format=csv | tee "$OUT/gpu.txt"
python3 -c "import warp as wp; wp.init(); print(wp.get_device('cuda:0').name)"
step=${1:-all}
if [ "$step" = all ] || [ "$step" = tests ]; then
  timeout 420 python3 -m pytest -q -x tests -p no:cacheprovider -k "cuda or render or bench" 2>&1 | tail -25 | tee "$OUT/tests.txt"
fi
if [ "$step" = all ] || [ "$step" = bench ]; then
  timeout 480 python3 -m warpfly.cli bench --device cuda --json --render-sizes 10000,100000 --behaviour-sizes 100000,1000000 ${BENCH_ARGS:-} > "$OUT/bench.json" 2> "$OUT/bench.err"
  python3 -c "import json,sys; from warpfly.bench import format_results; print(format_results(json.load(open('$OUT/bench.json'))))" | tee "$OUT/bench.txt"
  tail -5 "$OUT/bench.err"
fi
if [ "$step" = final ]; then  # a short pass: the CUDA tests, the render profile, the render split at 1e4 / 1e5
  timeout 170 python3 -m pytest -q tests -p no:cacheprovider -k "cuda" 2>&1 | tail -12 | tee "$OUT/tests.txt"
  timeout 60 python3 benchmarks/profile_render.py 100000 2>&1 | grep -v "^$" | head -32 | tee "$OUT/profile.txt"
  timeout 90 python3 -m warpfly.cli bench --device cuda --sizes 0 --behaviour-sizes 0 --render-sizes 10000,100000 --frames 3 2>&1 | tail -6 | tee "$OUT/render.txt"
fi
if [ "$step" = probe ]; then  # what bounds the GPU (benchmarks/gpu_probe.py), then the CUDA tests
  timeout 200 python3 benchmarks/gpu_probe.py flight 2>&1 | grep -v "^$" | tail -24 | tee "$OUT/probe_flight.txt"
  which ncu nsys cuobjdump 2>&1 | tee "$OUT/tools.txt"
  timeout 90 python3 benchmarks/gpu_probe.py render 2>&1 | grep -v "^$" | tail -24 | tee "$OUT/probe_render.txt"
  timeout 200 python3 -m pytest -q tests -p no:cacheprovider -k "cuda" 2>&1 | tail -12 | tee "$OUT/tests.txt"
fi
if [ "$step" = all ] || [ "$step" = render ]; then
  cd "$OUT" && timeout 300 python3 -m warpfly.cli render --device cuda --butterflies 100000 --width 1920 --height 1080 \
    --fps 60 --frames 120 --out "$OUT/swarm1e5.mp4" 2>&1 | tail -3
  python3 -c "import json; m=json.load(open('$OUT/swarm1e5.json')); print({k: m[k] for k in ('gl_renderer','pose_upload','pose_upload_note','detail','ms_per_frame','device')})"
fi
if [ -f "$OUT/swarm1e5.mp4" ]; then
  python3 -c "
import imageio_ffmpeg, numpy as np
from PIL import Image
g = imageio_ffmpeg.read_frames('$OUT/swarm1e5.mp4'); m = next(g); w, h = m['size']
last = None
for f in g: last = f
Image.fromarray(np.frombuffer(last, np.uint8).reshape(h, w, 3)).save('$OUT/swarm1e5_last.png')
print('decoded', m['codec'], m['pix_fmt'], m['size'])"
  rm -f "$OUT/swarm1e5.mp4"
fi
