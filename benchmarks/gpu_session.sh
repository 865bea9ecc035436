#!/usr/bin/env bash
# One call on the GPU machine, from the repository root, after the three copying calls of benchmarks/gpu_pack.sh
# (BENCHMARKS.md, "Packing an offline GPU machine"; carry .device/part2): the packed commit installed in /tmp/wf
# by .device/part2/session.sh, then `benchmarks/gpu.sh STEP ...` run there, e.g.
#   bash benchmarks/gpu_session.sh pipeline scale
set -euo pipefail
cd "$(dirname "$0")/.."
[ -f .device/part2/session.sh ] || { echo "gpu_session: .device/part2 is missing: run benchmarks/gpu_pack.sh and carry it" >&2; exit 3; }
exec bash .device/part2/session.sh bash benchmarks/gpu.sh "$@"
