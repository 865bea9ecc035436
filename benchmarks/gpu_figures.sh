#!/usr/bin/env bash
# Every GPU figure of issue 33 in one call, within one command's 10 minutes (DEADLINE_S, default 560 s from the
# start), the steps in order of importance, each under its own limit cut to the time left:
#   pipeline (1e6, 4e6: specialised and generic kernels, the flight kernel alone), scale (1e6 and 1e7 at 1080p end
#   to end with the default look, memory, the 1e7 pipeline), look (1e5 at 1080p: benchmarks/look_ab.py, the
#   default look and its variants, LOOK_ROUNDS rounds), tests (the CUDA half of the suite), then PEER (when set:
#   benchmarks/peer_torch.py, the flight substep as PyTorch array code against warpfly's kernel).
# Raw logs go to RAW (/tmp/figures/raw) as each step runs; after each step $OUT/raw.tar.gz is rewritten and the
# main logs copied to $OUT (the device tool returns 8 files at most), so a call cut short still returns what finished; the table is printed last
# (benchmarks/figures_table.py). On the GPU machine, after the three copying calls of benchmarks/gpu_pack.sh
# (BENCHMARKS.md, "Packing an offline GPU machine"):
#   bash .device/part2/session.sh bash benchmarks/gpu_figures.sh
# The tests need zarr's numcodecs among the packed wheels (without it they error at collection:
# benchmarks/ARCHIVE.md, fourteenth pass); the whole working tree of a call, a part included, must stay under 64 MiB.
set -uo pipefail
t_start=${T0:-$(date +%s)}  # T0: the command's start (the deadline then counts the assembly before this script too)
OUT=${OUT:-/tmp/out}
raw=${RAW:-/tmp/figures/raw}  # outside $OUT: the device tool returns 8 files at most, so $OUT gets the tar and 7
mkdir -p "$raw" "$OUT"
[ -f /tmp/site/env.sh ] && . /tmp/site/env.sh
[ -d /tmp/cache ] && export WARP_CACHE_PATH=${WARP_CACHE_PATH:-/tmp/cache}
chmod +x /tmp/site/imageio_ffmpeg/binaries/ffmpeg-* 2>/dev/null
left() { echo $(( ${DEADLINE_S:-560} - ($(date +%s) - t_start) )); }
lim() { local l; l=$(left); [ "$1" -lt "$l" ] && echo "$1" || echo "$l"; }
snap() {  # the raw logs so far, replaced atomically
  echo "== $1 done at $(( $(date +%s) - t_start )) s" | tee -a "$raw/steps.txt"
  tar czf "$OUT/raw.tmp" -C "$(dirname "$raw")" "$(basename "$raw")" && mv "$OUT/raw.tmp" "$OUT/raw.tar.gz"
  for f in gpu.txt pipeline.txt scale.json look_ab.json tests.txt peer.json table.md; do
    [ -f "$raw/$f" ] && cp "$raw/$f" "$OUT/"
  done
}
{ date -u +%FT%TZ; git log -1 --format='%H %s' 2>/dev/null | cut -c1-100 || true; git status --short 2>/dev/null | head -5
  [ -f COMMIT ] && echo "tree: git archive of $(cat COMMIT)"
  nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv,noheader
  python3 -c "import warp as wp; print('warp', wp.__version__)"; echo "WARP_CACHE_PATH=${WARP_CACHE_PATH:-}"
} 2>&1 | tee "$raw/gpu.txt"
for step in ${FIGURES_STEPS:-pipeline scale look tests peer}; do
  [ "$(left)" -gt 20 ] || { echo "== $step skipped: $(left) s left" | tee -a "$raw/steps.txt"; continue; }
  case "$step" in
  pipeline)
    timeout "$(lim 150)" python3 benchmarks/gpu_probe.py pipeline 2>&1 | grep -v "^$" | tee "$raw/pipeline.txt" ;;
  scale)
    timeout "$(lim 240)" python3 benchmarks/scale.py --sizes ${SCALE_SIZES:-1000000,10000000} --frames 30 \
      --json "$raw/scale.json" 2>&1 | grep -v "^$" | tee "$raw/scale.txt" ;;
  look)
    timeout "$(lim 150)" python3 benchmarks/look_ab.py --device cuda --n ${LOOK_N:-100000} --size 1920x1080 \
      --frames 120 --rounds ${LOOK_ROUNDS:-3} --json "$raw/look_ab.json" 2>&1 | grep -v "^Warp\|^Module" \
      | tee "$raw/look_ab.txt" ;;
  tests)
    timeout "$(lim 240)" python3 -m pytest -q tests -p no:cacheprovider -k cuda -rs 2>&1 | tail -25 \
      | tee "$raw/tests.txt" ;;
  peer)
    [ -f benchmarks/peer_torch.py ] && timeout "$(lim 150)" python3 benchmarks/peer_torch.py --json "$raw/peer.json" \
      2>&1 | grep -v "^Warp\|^Module" | tee "$raw/peer.txt" ;;
  esac
  snap "$step"
done
python3 benchmarks/figures_table.py "$raw" 2>&1 | tee "$raw/table.md"
snap table
