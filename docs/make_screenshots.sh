#!/usr/bin/env bash
# docs/make_screenshots.sh — remake docs/screenshot-*.png from fresh recordings.
#
# Each screenshot is a recording made by the command line, opened in the real Rerun web
# viewer (../shared/tools/rrd-screenshot: headless Chromium) at the end of the recording,
# exactly as a person opening the file sees it first; beside each PNG a caption (.txt) from
# the run's JSON. It is benchmarks/screenshots.py on the four cases the docs show (that
# script renders every kind of recording: python benchmarks/screenshots.py --list). Run it
# from anywhere after changing what a recording holds or how it is laid out:
#
#     docs/make_screenshots.sh              # all four
#     docs/make_screenshots.sh push         # only the named ones (circle eight compare push)
#
# RRD_SCREENSHOT overrides the tool's path, WAIT_S the seconds the page gets to render (90).
set -euo pipefail
cd "$(dirname "$0")/.."
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=(circle eight compare push)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python benchmarks/screenshots.py --out "$tmp" --prefix screenshot- --only "${names[@]}"
for name in "${names[@]}"; do
  cp "$tmp/screenshot-$name.png" "docs/screenshot-$name.png"
done
