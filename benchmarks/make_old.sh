#!/usr/bin/env bash
# The warpfly package of an older commit as .device/old/warpfly (for the A/Bs of gpu.sh pipeline and look, and
# benchmarks/look_frames.py's "before"): `bash benchmarks/make_old.sh [REF [CACHE]]` (default REF 1fc58fe: main
# before issue 17). With CACHE (a Warp kernel cache folder), REF's CUDA kernels are precompiled for sm_90 into it
# (benchmarks/precompile_sm90.py), so the A/B spends no device time compiling. `OLD=REF bash benchmarks/gpu_pack.sh`
# runs it and packs the result for the GPU machine.
set -euo pipefail
ref=${1:-1fc58fe}
cache=${2:-}
cd "$(git rev-parse --show-toplevel)"
rm -rf .device/old && mkdir -p .device/old/tmp
git archive "$ref" warpfly kernels scenes | tar -x -C .device/old/tmp
mv .device/old/tmp/warpfly .device/old/warpfly
mv .device/old/tmp/kernels .device/old/warpfly/kernels
mv .device/old/tmp/scenes .device/old/warpfly/scenes
rmdir .device/old/tmp
echo "$ref" > .device/old/REF
echo ".device/old/warpfly: $(git log -1 --format='%h %s' "$ref" | cut -c1-80)"
if [ -n "$cache" ]; then
  here=$PWD
  case "$cache" in /*) ;; *) cache="$here/$cache" ;; esac
  (cd /tmp && PYTHONPATH="$here/.device/old" WARP_CACHE_PATH="$cache" "${PYTHON:-python3}" "$here/benchmarks/precompile_sm90.py" \
    --no-probe | tail -1)
fi
