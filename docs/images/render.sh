#!/usr/bin/env bash
# Renders the README's pictures from the example scenes (the figures' command; README.md links here):
#   docs/cornell.png               scenes/cornell.json, path, 512 spp
#   docs/images/cornell-modes.png  the same scene in path (256 spp), Whitted (64 spp) and raster (16 spp)
#   docs/images/gallery.png        scenes/materials.json (path), scenes/textured.json (raster: trilinear
#                                  textures at a grazing angle), scenes/raster_demo.json (raster), each 384x256
#   docs/images/web-page.png       the web page in headless chromium, showing a finished Cornell job
#                                  (page_screenshot.mjs; needs build/browser-node from ctest -R browser)
# Usage: docs/images/render.sh [BUILD_DIR]      (default build; the Release binaries)
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=$(realpath "${1:-build}")/bin
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
render() { "$BIN/lucent" render "$@" --quiet; }

render scenes/cornell.json -o docs/cornell.png --spp 512
render scenes/cornell.json -o "$TMP/path.png" --spp 256
render scenes/cornell.json -o "$TMP/whitted.png" --mode whitted --spp 64
render scenes/cornell.json -o "$TMP/raster.png" --mode raster --spp 16
oiiotool "$TMP/path.png" "$TMP/whitted.png" "$TMP/raster.png" --mosaic:pad=4 3x1 -o docs/images/cornell-modes.png

render scenes/materials.json -o "$TMP/materials.png" --spp 256
render scenes/textured.json -o "$TMP/textured.png" --mode raster --spp 16
# raster_demo is 320x240; at the gallery's 384x256 (its vertical field of view kept) it shows a little more.
python3 -c 'import json, sys; d = json.load(open(sys.argv[1])); d["film"] = {"width": 384, "height": 256}
json.dump(d, open(sys.argv[2], "w"))' scenes/raster_demo.json "$TMP/raster_demo.json"
render "$TMP/raster_demo.json" -o "$TMP/raster_demo.png"
oiiotool "$TMP/materials.png" "$TMP/textured.png" "$TMP/raster_demo.png" --mosaic:pad=4 3x1 \
  -o docs/images/gallery.png

NODE_DIR=$(realpath "${1:-build}")/browser-node
if [[ -f "$NODE_DIR/node_modules/playwright-core/package.json" && -x /usr/bin/chromium ]]; then
  DATA=$(mktemp -d -p "$TMP")
  PORT=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
  "$BIN/lucentd" --port "$PORT" --data "$DATA" --assets scenes --log-level warn &
  PID=$!
  trap 'kill $PID 2>/dev/null; wait $PID 2>/dev/null; rm -rf "$TMP"' EXIT
  for _ in $(seq 1 100); do curl -fs "http://127.0.0.1:$PORT/healthz" >/dev/null 2>&1 && break; sleep 0.1; done
  NODE_PATH="$NODE_DIR/node_modules" node docs/images/page_screenshot.mjs "http://127.0.0.1:$PORT" /usr/bin/chromium \
    "$(mktemp -d -p "$TMP")" docs/images/web-page.png scenes/cornell.json
else
  echo "render.sh: no playwright-core in $NODE_DIR or no chromium: docs/images/web-page.png not taken" >&2
fi
ls -l docs/cornell.png docs/images/*.png
