#!/usr/bin/env bash
# Packs everything an offline GPU machine (Python 3.12, no warp-lang, no network, at most 64 MiB carried per call)
# needs to run this commit's benchmarks and CUDA tests, into four folders under .device/ (git-ignored):
#   part1  the first 58 MB of warp-lang's library             -> call 1: cp .device/part1/* /tmp/
#   part3  the wheels warpfly and its tests need, as installed here (versions from this environment)
#                                                              -> call 2: mkdir -p /tmp/part3 && cp -r .device/part3/* /tmp/part3/
#   part4  this commit as a git archive, imageio-ffmpeg, the sm_90 kernel cache (benchmarks/precompile_sm90.py) and,
#          with OLD=REF, REF's warpfly package for gpu.sh's A/Bs (benchmarks/make_old.sh; its kernels in the cache too)
#                                                              -> call 3: mkdir -p /tmp/part4 && cp -r .device/part4/* /tmp/part4/
#   part2  the rest of warp-lang, the GL loader packages, assemble.sh and session.sh
#                                                              -> call 4: bash .device/part2/session.sh COMMAND ...
# session.sh unpacks the archive into /tmp/wf, installs it with the wheels into /tmp/site, sets up EGL, and runs
# COMMAND there (so uncommitted files of the calling checkout never reach the measurement), e.g.
#   bash .device/part2/session.sh bash benchmarks/gpu_figures.sh
#   bash benchmarks/gpu_session.sh pipeline look      (the same for benchmarks/gpu.sh's steps)
# The calls must follow each other within the machine's idle release (about 30 s).
set -euo pipefail
root=$(git rev-parse --show-toplevel)
cd "$root"
grep -qx '/.device/' .git/info/exclude 2>/dev/null || echo '/.device/' >> .git/info/exclude
py=${PYTHON:-python3}
ver() { $py -c "import importlib.metadata as m; print(m.version('$1'))"; }
rm -rf .device && mkdir -p .device/part1 .device/part2/gl .device/part3/wheels .device/part4 .device/tmp
plat="--only-binary=:all: --python-version 3.12 --implementation cp --platform manylinux_2_34_x86_64 --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 --platform manylinux1_x86_64"

# warp-lang, split across part1 and part2
$py -m pip download -q --no-deps $plat -d .device/tmp "warp-lang==$(ver warp-lang)"
( cd .device/tmp && $py -m zipfile -e warp_lang-*.whl site )
mv .device/tmp/site/warp/bin/warp.so .device/tmp/warp.so
xz -T2 -6 -c .device/tmp/warp.so > .device/tmp/warp.so.xz
split -b 58M .device/tmp/warp.so.xz .device/tmp/warp.so.xz.
mv .device/tmp/warp.so.xz.aa .device/part1/ && mv .device/tmp/warp.so.xz.a? .device/part2/
( cd .device/tmp/site && tar cf - . | xz -T2 -6 > ../../part2/warp-rest.tar.xz )

# the GL loader libraries offscreen EGL needs (the machine has the NVIDIA driver's EGL, not the loader)
o='-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64'
mkdir -p /tmp/amd64/partial && { apt-get $o update >/dev/null 2>&1 || true; }
( cd .device/part2/gl && apt-get $o download libvulkan1 libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2 >/dev/null 2>&1 ) \
  || echo "gpu_pack: could not download the GL loader packages; rendering on the GPU machine will fail" >&2

# the wheels the machine lacks (it has numpy, scipy, pillow, imageio, PyTorch, pytest): warpfly's and its tests'
for p in trimesh pyrender-maintained PyOpenGL pyglet networkx freetype-py pydantic pydantic-core annotated-types \
         typing-inspection click tqdm zarr numcodecs donfig google-crc32c hypothesis sortedcontainers PyYAML; do
  $py -m pip download -q --no-deps $plat -d .device/part3/wheels "$p==$(ver "$p")" 2>&1 | grep -v "^WARNING" || true
done

# this commit, the bundled ffmpeg (a wheel too big for one call: its installed folder, xz'd) and the kernel cache
git archive --format=tar HEAD | xz -T2 -3 > .device/part4/src.tar.xz
git rev-parse HEAD > .device/part4/COMMIT
site=$($py -c "import imageio_ffmpeg, os; print(os.path.dirname(os.path.dirname(imageio_ffmpeg.__file__)))")
tar cf - -C "$site" imageio_ffmpeg "imageio_ffmpeg-$(ver imageio-ffmpeg).dist-info" | xz -T2 -6 > .device/part4/iff.tar.xz
# (compiled from this checkout's installed package: a module edited since HEAD misses the cache and compiles there)
WARP_CACHE_PATH="$root/.device/tmp/cache" $py benchmarks/precompile_sm90.py >/dev/null
if [ -n "${OLD:-}" ]; then  # the older commit's package, unpacked by session.sh into /tmp/wf/.device/old
  PYTHON=$py bash benchmarks/make_old.sh "$OLD" .device/tmp/cache
  tar cf - -C .device old | xz -T2 -6 > .device/part4/old.tar.xz && rm -rf .device/old
fi
tar cf - -C .device/tmp cache | xz -T2 -3 > .device/part4/cache.tar.xz
rm -rf .device/tmp

cat > .device/part2/assemble.sh <<'EOS'
#!/usr/bin/env bash
# rebuilds warp-lang and the wheels into /tmp/site on the GPU machine, then installs the current folder there
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
[ -f /tmp/warp.so.xz.aa ] || { echo "assemble: /tmp/warp.so.xz.aa is missing: the machine is fresh, copy .device/part1 to /tmp again" >&2; exit 3; }
[ -d /tmp/part3/wheels ] || { echo "assemble: /tmp/part3 is missing: copy .device/part3 there" >&2; exit 3; }
mkdir -p /tmp/site
if [ ! -f /tmp/site/warp/bin/warp.so ]; then
  tar xJf "$here/warp-rest.tar.xz" -C /tmp/site
  cat /tmp/warp.so.xz.aa "$here"/warp.so.xz.a[b-z] | xz -d -T0 > /tmp/warp.so.part && mv /tmp/warp.so.part /tmp/site/warp/bin/warp.so
fi
for w in /tmp/part3/wheels/*.whl; do python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site "$w"; done
for f in "$here"/gl/*.deb; do [ -e "$f" ] && dpkg -x "$f" /; done
ldconfig
cat > /tmp/site/env.sh <<'EOV'
export PYTHONPATH=/tmp/site PYOPENGL_PLATFORM=egl PYGLET_HEADLESS=1 PYTHONUNBUFFERED=1
export __EGL_VENDOR_LIBRARY_FILENAMES=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
export WARP_CACHE_PATH=/tmp/cache
EOV
export PYTHONPATH=/tmp/site
python3 -m pip install -q --no-index --no-deps --no-build-isolation --no-compile --upgrade --target /tmp/site . >/dev/null
python3 -c "import warp as wp; wp.config.quiet=True; wp.init(); print('warp', wp.__version__, wp.get_devices())"
EOS
cat > .device/part2/session.sh <<'EOS'
#!/usr/bin/env bash
# on the GPU machine: the packed commit in /tmp/wf, installed with its wheels, then "$@" run there
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
[ -f /tmp/part4/src.tar.xz ] || { echo "session: /tmp/part4 is missing: copy .device/part4 there" >&2; exit 3; }
rm -rf /tmp/wf && mkdir -p /tmp/wf && tar xJf /tmp/part4/src.tar.xz -C /tmp/wf && cp /tmp/part4/COMMIT /tmp/wf/
[ -d /tmp/cache ] || tar xJf /tmp/part4/cache.tar.xz -C /tmp
[ -f /tmp/part4/old.tar.xz ] && mkdir -p /tmp/wf/.device && tar xJf /tmp/part4/old.tar.xz -C /tmp/wf/.device
cd /tmp/wf && bash "$here/assemble.sh" | tail -1
[ -d /tmp/site/imageio_ffmpeg ] || tar xJf /tmp/part4/iff.tar.xz -C /tmp/site
chmod +x /tmp/site/imageio_ffmpeg/binaries/ffmpeg-* 2>/dev/null || true
. /tmp/site/env.sh
echo "session: $(cat COMMIT) on $(nvidia-smi --query-gpu=name,driver_version --format=csv,noheader)"
"$@"
EOS
chmod +x .device/part2/*.sh
du -sh .device/part1 .device/part2 .device/part3 .device/part4
for d in .device/part*; do
  [ "$(du -sm "$d" | cut -f1)" -lt 62 ] || echo "gpu_pack: $d is over 62 MB: the call that carries it may be refused" >&2
done
