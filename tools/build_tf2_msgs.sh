#!/usr/bin/env bash
# Build the tf2_msgs interface package (interfaces/tf2_msgs) and install it into a venv, where
# `import tf2_msgs.msg` fails: the Jazzy wheels of PyPI have no tf2_msgs, so scene_publisher could
# not publish /tf there. make venv runs it; usage: tools/build_tf2_msgs.sh VENV
#
# * Skipped where tf2_msgs is importable and not built by this script (a real ROS 2 install, or a
#   tf2_msgs from elsewhere), and where this script's build of the same sources is installed already.
# * Else: the pinned build tools (requirements-tf2-build.txt) into the venv, then cmake configures,
#   builds and installs the package into the venv's prefix, in a build folder of its own outside the
#   source tree (a temporary one, removed afterwards). The libraries go to VENV/lib, next to those of
#   the rclpy wheels, whose library path (ros_wheels_bootstrapper) covers that folder; their RUNPATH
#   names it too.
# * Any failure exits non-zero with the step that failed and the end of its log: no silent fallback.
set -euo pipefail

die() { echo "build_tf2_msgs: error: $*" >&2; exit 1; }

[ $# -eq 1 ] || die "usage: $0 VENV"
REPO="$(cd "$(dirname "$0")/.." && pwd)"
SRC="$REPO/interfaces/tf2_msgs"
VENV="$(cd "$1" && pwd)"
PY="$VENV/bin/python"
MARK="$VENV/share/tf2_msgs/aco_crawl_build"
[ -x "$PY" ] || die "no Python at $PY"

# What this build is of: the package's sources, the build tools' pins and this script.
digest="$(cat "$SRC/package.xml" "$SRC/CMakeLists.txt" "$SRC"/msg/*.msg "$REPO/requirements-tf2-build.txt" "$0" \
          | sha256sum | cut -d' ' -f1)"
if "$PY" -c 'import tf2_msgs.msg' 2>/dev/null; then
    if [ ! -f "$MARK" ]; then
        echo "build_tf2_msgs: tf2_msgs is importable ($("$PY" -c 'import tf2_msgs; print(tf2_msgs.__path__[0])')), not building it"
        exit 0
    fi
    if [ "$(cat "$MARK")" = "$digest" ]; then
        echo "build_tf2_msgs: tf2_msgs built from these sources is installed, not building it again"
        exit 0
    fi
fi

command -v cmake >/dev/null || die "cmake not found: building tf2_msgs needs cmake, make and a C/C++ compiler (Debian: apt-get install cmake g++)"
command -v c++ >/dev/null || die "no C++ compiler (c++) found: building tf2_msgs needs one (Debian: apt-get install g++)"

start=$SECONDS
BUILD="$(mktemp -d -t tf2_msgs_build.XXXXXX)"
trap 'rm -rf "$BUILD"' EXIT

step() {  # step NAME COMMAND...: run COMMAND with its output in the build folder's NAME.log
    local name="$1"; shift
    if ! "$@" >"$BUILD/$name.log" 2>&1; then
        echo "build_tf2_msgs: the $name step failed; the end of its log:" >&2
        tail -n 40 "$BUILD/$name.log" >&2
        die "tf2_msgs was not built (the $name step: $*)"
    fi
}

echo "build_tf2_msgs: building tf2_msgs into $VENV"
step pip "$VENV/bin/pip" install -q -r "$REPO/requirements-tf2-build.txt"
step configure cmake -S "$SRC" -B "$BUILD/cmake" \
    -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
    -DCMAKE_INSTALL_PREFIX="$VENV" -DCMAKE_PREFIX_PATH="$VENV" \
    -DPython3_EXECUTABLE="$PY" \
    '-DCMAKE_INSTALL_RPATH=$ORIGIN;$ORIGIN/../../..'
step build cmake --build "$BUILD/cmake" -j "$(nproc)"
step install cmake --install "$BUILD/cmake"

# The installed package must import and load its typesupport libraries.
step check "$PY" -c '
from tf2_msgs.msg import TF2Error, TFMessage
for msg in (TFMessage, TF2Error):
    type(msg).__import_type_support__()
    assert type(msg)._TYPE_SUPPORT is not None, msg
'
echo "$digest" > "$MARK"
echo "build_tf2_msgs: tf2_msgs built and installed in $((SECONDS - start)) s"
