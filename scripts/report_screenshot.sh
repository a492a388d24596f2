#!/usr/bin/env bash
# Regenerates docs/report.png, the README's picture of the HTML check report of the bundled
# campaign: the report's header and verdict matrix and the first two plots of run 2 (the
# failing run), cut from report.html and rendered by headless Chromium
# (apt-get install chromium). Run from anywhere; writes cypress-bayou-out/ if missing.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/bridgebounds-target}"
cargo build --release --no-default-features --quiet
BIN="$CARGO_TARGET_DIR/release/bridgebounds"
if [ ! -f cypress-bayou-out/campaign.bounds.mcap ]; then
  "$BIN" run recordings/cypress-bayou --force >/dev/null || true
fi
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
"$BIN" check cypress-bayou-out/campaign.bounds.mcap --html "$TMP/report.html" >/dev/null || true
python3 - "$TMP/report.html" "$TMP/excerpt.html" <<'PY'
import sys
html = open(sys.argv[1], encoding="utf-8").read()
head = html[: html.index("<h2>Campaign</h2>")]
run2 = html.index('<section class="run" id="run-run2">')
end = run2
for _ in range(2):
    end = html.index("</figure>", end) + len("</figure>")
open(sys.argv[2], "w", encoding="utf-8").write(head + html[run2:end] + "</section></body></html>")
PY
chromium --headless --no-sandbox --disable-gpu --hide-scrollbars --force-device-scale-factor=1 \
  --screenshot="$PWD/docs/report.png" --window-size=800,1900 "file://$TMP/excerpt.html" 2>/dev/null
echo "wrote docs/report.png"
