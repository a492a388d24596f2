#!/usr/bin/env bash
# Regenerates examples/screenshots/rerun-cypress-bayou.png, the README's picture of the real
# Rerun viewer (0.36.3) on the bundled campaign, so that it stays true when the layout
# changes. Runs the pipeline (`run`) into a temporary directory, opens its campaign.rrd in
# the viewer under Xvfb with Mesa's Vulkan software renderer (lavapipe; the OpenGL one lacks
# the R32Float render targets the viewer needs) and lets the viewer write the screenshot.
#
# Installs what it needs when missing (idempotent): xvfb, xdotool, mesa-vulkan-drivers (apt-get, as
# root or through sudo) and rerun-sdk==0.36.3 in $HOME/.cache/bridgebounds-venv (pip), and
# Pillow to scale the picture when the system's python3 lacks it.
#
#   scripts/rerun_screenshot.sh [OUT.png]     (default: the README's picture)
#
# The viewer opens on the first failing run's tab (run2 of the bundled campaign), as the
# export's layout says. SCREENSHOT_SIZE sets the window size (default 1600x1000).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${1:-examples/screenshots/rerun-cypress-bayou.png}"
SIZE="${SCREENSHOT_SIZE:-1600x1000}"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/bridgebounds-target}"
VENV="$HOME/.cache/bridgebounds-venv"

need_apt=()
command -v Xvfb >/dev/null 2>&1 || need_apt+=(xvfb)
command -v xdotool >/dev/null 2>&1 || need_apt+=(xdotool)
ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 || need_apt+=(mesa-vulkan-drivers)
if [ "${#need_apt[@]}" -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi
if [ ! -x "$VENV/bin/rerun" ]; then
  [ -x "$VENV/bin/python3" ] || python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check "rerun-sdk==0.36.3"
fi

cargo build --release --quiet --bin bridgebounds
BIN="$CARGO_TARGET_DIR/release/bridgebounds"
WORK="$(mktemp -d)"
XVFB_PID=""
cleanup() {
  [ -n "$XVFB_PID" ] && kill "$XVFB_PID" 2>/dev/null || true
  rm -rf "$WORK"
}
trap cleanup EXIT

status=0
"$BIN" run recordings/cypress-bayou --out "$WORK/out" >/dev/null 2>&1 || status=$?
# The bundled campaign holds a failing run by design: exit code 1 is the expected outcome.
[ "$status" -eq 1 ] || { echo "bridgebounds run ended with $status (expected 1)" >&2; exit 1; }
RRD="$WORK/out/campaign.rrd"

# A free X display number.
DISPLAY_NUM=99
while [ -e "/tmp/.X${DISPLAY_NUM}-lock" ]; do DISPLAY_NUM=$((DISPLAY_NUM + 1)); done
Xvfb ":$DISPLAY_NUM" -screen 0 "${SIZE}x24" >/dev/null 2>&1 &
XVFB_PID=$!
sleep 2
# The pointer in a corner, so that no hover tooltip covers a panel.
DISPLAY=":$DISPLAY_NUM" xdotool mousemove 1 1 >/dev/null 2>&1 || true
mkdir -p "$(dirname "$OUT")"
# Scale factor 1: the picture is SIZE pixels (and the software renderer twice as fast).
DISPLAY=":$DISPLAY_NUM" WGPU_BACKEND=vulkan RERUN_ANALYTICS=0 WINIT_X11_SCALE_FACTOR=1 \
  timeout 180 "$VENV/bin/rerun" "$RRD" --window-size "$SIZE" --screenshot-to "$WORK/shot.png" \
  >/dev/null 2>&1 || true
[ -s "$WORK/shot.png" ] || { echo "the viewer wrote no screenshot" >&2; exit 1; }
# The viewer may render at a scale factor of 2 under Xvfb: bring the picture to SIZE pixels
# (Pillow: the system's python3 if it has it, else pip in the venv).
PY=python3
python3 -c "import PIL" 2>/dev/null || {
  "$VENV/bin/pip" install --quiet --disable-pip-version-check "pillow==13.0.0"
  PY="$VENV/bin/python3"
}
"$PY" - "$WORK/shot.png" "$OUT" "$SIZE" <<'PYEOF'
import sys
from PIL import Image
src, dst, size = sys.argv[1], sys.argv[2], sys.argv[3]
w, h = (int(v) for v in size.split("x"))
img = Image.open(src)
if img.size != (w, h):
    img = img.resize((w, h), Image.LANCZOS)
img.save(dst, optimize=True)
PYEOF
echo "wrote $OUT"
