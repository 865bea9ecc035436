#!/usr/bin/env bash
# The warpfly package of an older commit as .device/old/warpfly (for the A/Bs of gpu.sh pipeline and look, and
# benchmarks/look_frames.py's "before"): `bash benchmarks/make_old.sh REF` (default 1fc58fe: main before issue 17).
# Run it after tools/device-pack (which empties .device/) and benchmarks/precompile_sm90.py (then REF's kernels are
# precompiled into .device/cache as well).
set -euo pipefail
ref=${1:-1fc58fe}
cd "$(git rev-parse --show-toplevel)"
rm -rf .device/old && mkdir -p .device/old/tmp
git archive "$ref" warpfly kernels scenes | tar -x -C .device/old/tmp
mv .device/old/tmp/warpfly .device/old/warpfly
mv .device/old/tmp/kernels .device/old/warpfly/kernels
mv .device/old/tmp/scenes .device/old/warpfly/scenes
rmdir .device/old/tmp
echo "$ref" > .device/old/REF
echo ".device/old/warpfly: $(git log -1 --format='%h %s' "$ref" | cut -c1-80)"
if [ -d .device/cache ]; then  # its kernels into the sm_90 cache too, so the A/B spends no device time compiling
  here=$PWD
  (cd /tmp && PYTHONPATH="$here/.device/old" WARP_CACHE_PATH="$here/.device/cache" python "$here/benchmarks/precompile_sm90.py" \
    --no-probe | tail -1)
fi
