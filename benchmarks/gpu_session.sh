#!/usr/bin/env bash
# One call on the GPU machine after the first (`cp .device/part1/* /tmp/`, ../shared/GPU.md), from the repo root:
# assemble the packed site (skipped with REASSEMBLE=0 when it is there), the extra wheels of .device/whl and
# .device/whl2, the precompiled kernels of .device/cache (benchmarks/precompile_sm90.py), then
# `benchmarks/gpu.sh STEP ...`. Carry .device/part2 (and whl, cache, old as needed) in that call.
[ -f /tmp/site/env.sh ] && [ "${REASSEMBLE:-1}" = 0 ] || bash .device/part2/assemble.sh > /tmp/asm.log 2>&1 || tail -5 /tmp/asm.log
. /tmp/site/env.sh
ls .device/whl/*.whl >/dev/null 2>&1 && python3 -m pip install -q --no-index --no-deps --upgrade --target /tmp/site .device/whl/*.whl 2>&1 | tail -2
ls .device/whl2/*.whl >/dev/null 2>&1 && python3 -m pip install -q --no-index --no-deps --upgrade --target /tmp/site .device/whl2/*.whl 2>&1 | tail -2
[ -d .device/cache ] && export WARP_CACHE_PATH=$PWD/.device/cache
git log -1 --format='%h %s' 2>/dev/null | cut -c1-80; git status --short | head -5
bash benchmarks/gpu.sh "$@"
