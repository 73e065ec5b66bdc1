#!/usr/bin/env bash
# Build libfilter_lmsa.so, the MeshLab filter plugin that exposes lazyrig's LMSA filters.
#
#   plugin/build.sh [pymeshlab|gui|all]     (default: pymeshlab)
#
#   pymeshlab -> plugin/build/pymeshlab/libfilter_lmsa.so    (double precision, "2025.07d";
#                load with pymeshlab.load_plugin(path))
#   gui       -> plugin/build/meshlab-gui/libfilter_lmsa.so  (single precision, "2025.07"),
#                plus a MeshLab 2025.07 GUI built from the same source in
#                plugin/_build/meshlab-gui-app/src/distrib/meshlab (the plugin is installed into its
#                plugins/ folder, its Python bridge into plugins/lmsa/liblmsa_pybridge.so)
#
# MeshLab's headers come from Debian's source package (meshlab_2025.07~dfsg.orig.tar.xz,
# the MeshLab-2025.07 tag with vcglib), fetched with a private apt configuration under
# plugin/_deps (the system's apt sources are not touched). Build trees go to plugin/_build.
# Idempotent: each step is skipped when its output is up to date.
#
# Environment: PYTHON (default: <repo>/.venv/bin/python, must have pymeshlab and lazyrig),
#   LMSA_JOBS (default 2), LAZYRIG_REGISTRY_MODULE (default lazyrig.meshlab.registry).
# Exit codes: 0 built, 3 prerequisites missing (one message says what to install), 1 failure.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
DEPS="$HERE/_deps"
BUILD="$HERE/_build"
OUT="$HERE/build"
JOBS="${LMSA_JOBS:-2}"
PYTHON="${PYTHON:-$REPO/.venv/bin/python}"
WHAT="${1:-pymeshlab}"
MESHLAB_VERSION=2025.07
ORIG_TARBALL="meshlab_${MESHLAB_VERSION}~dfsg.orig.tar.xz"
ORIG_SHA256=d22c98d362f2a284e481af8dbfc272b2222f5b9c67b3cf8bec57d1c3161886f4
DEBIAN_PACKAGES="cmake g++ ninja-build qtbase5-dev libqt5opengl5-dev libglew-dev libeigen3-dev libglu1-mesa-dev xz-utils"

case "$WHAT" in pymeshlab|gui|all) ;; *) echo "usage: $0 [pymeshlab|gui|all]" >&2; exit 1;; esac

say() { echo "plugin/build.sh: $*" >&2; }
NICE=(nice -n 19)

# ---- prerequisites: one message naming everything that is missing ------------------------
check_prerequisites() {
  local missing=() pkgs=()
  command -v cmake >/dev/null 2>&1 || { missing+=(cmake); pkgs+=(cmake); }
  command -v c++ >/dev/null 2>&1 || { missing+=("C++ compiler"); pkgs+=(g++); }
  command -v ninja >/dev/null 2>&1 || { missing+=(ninja); pkgs+=(ninja-build); }
  command -v xz >/dev/null 2>&1 || { missing+=(xz); pkgs+=(xz-utils); }
  [ -f /usr/lib/x86_64-linux-gnu/cmake/Qt5Widgets/Qt5WidgetsConfig.cmake ] || ls /usr/lib/*/cmake/Qt5Widgets/Qt5WidgetsConfig.cmake >/dev/null 2>&1 \
    || { missing+=("Qt5 development files"); pkgs+=(qtbase5-dev); }
  ls /usr/lib/*/cmake/Qt5OpenGL/Qt5OpenGLConfig.cmake >/dev/null 2>&1 || { missing+=("Qt5 OpenGL development files"); pkgs+=(libqt5opengl5-dev); }
  [ -f /usr/include/GL/glew.h ] || { missing+=(GLEW headers); pkgs+=(libglew-dev); }
  [ -f /usr/include/GL/glu.h ] || { missing+=(GLU headers); pkgs+=(libglu1-mesa-dev); }
  [ -f /usr/share/eigen3/cmake/Eigen3Config.cmake ] || { missing+=(Eigen3); pkgs+=(libeigen3-dev); }
  if [ ! -f "$DEPS/src/meshlab/ML_VERSION" ] && ! command -v apt-get >/dev/null 2>&1; then
    missing+=("apt-get (to fetch Debian's meshlab source)")
  fi
  local pyinfo
  if ! pyinfo="$("$PYTHON" - <<'EOF' 2>/dev/null
import os, sysconfig, importlib.util
inc = sysconfig.get_paths()["include"]
ok_h = os.path.exists(os.path.join(inc, "Python.h"))
pm = importlib.util.find_spec("pymeshlab")
lr = importlib.util.find_spec("lazyrig")
print(int(ok_h), int(pm is not None), int(lr is not None))
EOF
)"; then
    missing+=("Python at $PYTHON (run 'make test' once to create .venv)")
  else
    read -r has_h has_pm has_lr <<<"$pyinfo"
    [ "$has_h" = 1 ] || missing+=("Python.h for $PYTHON (install that Python's development headers)")
    [ "$has_pm" = 1 ] || missing+=("pymeshlab in $PYTHON")
    [ "$has_lr" = 1 ] || missing+=("lazyrig in $PYTHON (pip install -e .)")
  fi
  if [ "${#missing[@]}" -gt 0 ]; then
    local what="" item
    for item in "${missing[@]}"; do what="${what:+$what, }$item"; done
    local hint=""
    [ "${#pkgs[@]}" -gt 0 ] && hint=" Install with: apt-get install -y --no-install-recommends ${pkgs[*]}"
    say "cannot build libfilter_lmsa.so: missing $what.$hint (or run .ci/build_plugin as root)"
    exit 3
  fi
}

# ---- MeshLab 2025.07 source from Debian (private apt configuration) ----------------------
fetch_meshlab_source() {
  local src="$DEPS/src"
  if [ -f "$src/meshlab/ML_VERSION" ] && [ -f "$src/meshlab/src/vcglib/vcg/complex/complex.h" ]; then
    return 0
  fi
  mkdir -p "$DEPS/apt/lists/partial" "$DEPS/apt/cache/archives/partial" "$src"
  if [ ! -f "$src/$ORIG_TARBALL" ]; then
    # The mirror the system already uses (deb822 or one-line format), default deb.debian.org.
    local mirror
    mirror="$(grep -rhoE 'https?://[^ ]*debian[^ ]*' /etc/apt/sources.list /etc/apt/sources.list.d/ 2>/dev/null \
      | grep -v security | grep -vE 'snapshot|nodesource|google' | head -1 || true)"
    mirror="${mirror:-http://deb.debian.org/debian}"
    local keyring=/usr/share/keyrings/debian-archive-keyring.gpg
    echo "deb-src [signed-by=$keyring] $mirror unstable main" >"$DEPS/apt/sources.list"
    local opts=(-o "Dir::Etc::sourcelist=$DEPS/apt/sources.list" -o "Dir::Etc::sourceparts=-"
      -o "Dir::State::Lists=$DEPS/apt/lists" -o "Dir::Cache=$DEPS/apt/cache" -o "Debug::NoLocking=1"
      -o "APT::Sandbox::User=root")
    say "fetching Debian's meshlab source package from $mirror (unstable, private apt config)"
    apt-get "${opts[@]}" -qq update
    # Only the upstream tarball is needed; the .dsc/.debian.tar may 404 on some mirrors.
    (cd "$src" && apt-get "${opts[@]}" -qq source --download-only meshlab >/dev/null 2>&1 || true)
    if [ ! -f "$src/$ORIG_TARBALL" ]; then
      say "Debian unstable no longer offers $ORIG_TARBALL ($(ls "$src" | tr '\n' ' ')); see plugin/README.md"
      exit 1
    fi
  fi
  local sum
  sum="$(sha256sum "$src/$ORIG_TARBALL" | cut -d' ' -f1)"
  if [ "$sum" != "$ORIG_SHA256" ]; then
    say "warning: $ORIG_TARBALL sha256 $sum differs from the one this script was written against"
  fi
  local top
  top="$(tar -tJf "$src/$ORIG_TARBALL" | sed -n 1p | cut -d/ -f1)"
  tar -xJf "$src/$ORIG_TARBALL" -C "$src"
  ln -sfn "$top" "$src/meshlab"
  [ "$(cat "$src/meshlab/ML_VERSION")" = "$MESHLAB_VERSION" ] || { say "unexpected ML_VERSION"; exit 1; }
}

python_info() {
  "$PYTHON" - <<'EOF'
import os, sys, sysconfig
import pymeshlab
print(sysconfig.get_paths()["include"])
print(os.path.join(os.path.dirname(pymeshlab.__file__), "lib"))
libdir = sysconfig.get_config_var("LIBDIR") or ""
ldlib = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
print(os.path.join(libdir, ldlib))
print(os.path.abspath(sys.executable))
EOF
}

generate_filter_table() {
  mkdir -p "$BUILD"
  "$PYTHON" "$HERE/gen_filter_table.py" "$BUILD/filter_table.json"
}

configure_and_build_plugin() {  # variant builddir outdir extra-cmake-args...
  local variant="$1" bdir="$2" odir="$3"; shift 3
  "${NICE[@]}" cmake -G Ninja -S "$HERE" -B "$bdir" -DCMAKE_BUILD_TYPE=Release \
    -DLMSA_VARIANT="$variant" -DMESHLAB_SOURCE_DIR="$DEPS/src/meshlab" \
    -DLMSA_FILTER_TABLE="$BUILD/filter_table.json" -DLMSA_PYTHON_INCLUDE="$PY_INCLUDE" "$@" >"$bdir.configure.log" 2>&1 \
    || { cat "$bdir.configure.log" >&2; say "cmake configure failed ($variant)"; exit 1; }
  "${NICE[@]}" cmake --build "$bdir" -j "$JOBS" || { say "build failed ($variant)"; exit 1; }
  mkdir -p "$odir"
  cp -f "$bdir/libfilter_lmsa.so" "$odir/libfilter_lmsa.so.tmp"
  mv -f "$odir/libfilter_lmsa.so.tmp" "$odir/libfilter_lmsa.so"
  if [ -f "$bdir/liblmsa_pybridge.so" ]; then  # gui: the Python bridge, dlmopen()ed from lmsa/
    mkdir -p "$odir/lmsa"
    cp -f "$bdir/liblmsa_pybridge.so" "$odir/lmsa/liblmsa_pybridge.so"
  fi
  say "built $odir/libfilter_lmsa.so"
}

build_pymeshlab_variant() {
  configure_and_build_plugin pymeshlab "$BUILD/pymeshlab" "$OUT/pymeshlab" \
    -DMESHLAB_COMMON_LIB="$PYMESHLAB_LIB/libmeshlab-common.so" -DMESHLAB_QT_LIB_DIR="$PYMESHLAB_LIB"
}

build_meshlab_gui() {
  local app="$BUILD/meshlab-gui-app"
  mkdir -p "$app"
  if [ ! -f "$app/build.ninja" ]; then
    "${NICE[@]}" cmake -G Ninja -S "$DEPS/src/meshlab" -B "$app" -DCMAKE_BUILD_TYPE=Release \
      -DMESHLAB_BUILD_MINI=ON "-DMESHLAB_PLUGINS=meshlabplugins/io_base" \
      -DMESHLAB_ALLOW_OPTIONAL_EXTERNAL_LIBRARIES=OFF >"$app.configure.log" 2>&1 \
      || { cat "$app.configure.log" >&2; say "MeshLab configure failed"; exit 1; }
  fi
  say "building MeshLab $MESHLAB_VERSION GUI (meshlab + io_base; ~8-15 min on 2 cores the first time)"
  "${NICE[@]}" cmake --build "$app" -j "$JOBS" --target meshlab io_base >"$app.build.log" 2>&1 \
    || { tail -40 "$app.build.log" >&2; say "MeshLab build failed"; exit 1; }
}

build_gui_variant() {
  build_meshlab_gui
  local distrib="$BUILD/meshlab-gui-app/src/distrib"
  configure_and_build_plugin gui "$BUILD/meshlab-gui" "$OUT/meshlab-gui" \
    -DMESHLAB_COMMON_LIB="$distrib/libmeshlab-common.so" -DMESHLAB_QT_LIB_DIR= \
    -DLMSA_LIBPYTHON="$LIBPYTHON" -DLMSA_DEFAULT_PYTHON="$VENV_PYTHON"
  mkdir -p "$distrib/plugins/lmsa"
  cp -f "$OUT/meshlab-gui/libfilter_lmsa.so" "$distrib/plugins/libfilter_lmsa.so"
  cp -f "$OUT/meshlab-gui/lmsa/liblmsa_pybridge.so" "$distrib/plugins/lmsa/liblmsa_pybridge.so"
  say "installed into $distrib/plugins (run $distrib/meshlab)"
}

check_prerequisites
fetch_meshlab_source
{ read -r PY_INCLUDE; read -r PYMESHLAB_LIB; read -r LIBPYTHON; read -r VENV_PYTHON; } < <(python_info)
generate_filter_table
case "$WHAT" in
  pymeshlab) build_pymeshlab_variant ;;
  gui) build_gui_variant ;;
  all) build_pymeshlab_variant; build_gui_variant ;;
esac
