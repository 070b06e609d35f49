#!/usr/bin/env bash
# docs/make_screenshots.sh — remake docs/screenshot-*.png from fresh recordings.
#
# Each screenshot is a recording made by the command line, opened in the real Rerun web
# viewer (../shared/tools/rrd-screenshot: headless Chromium) at the end of the recording,
# exactly as a person opening the file sees it first. Run it from anywhere after changing
# what a recording holds or how it is laid out:
#
#     docs/make_screenshots.sh              # all four
#     docs/make_screenshots.sh push         # only the named ones (circle eight compare push)
#
# RRD_SCREENSHOT overrides the tool's path, WAIT_S the seconds the page gets to render (90).
set -euo pipefail
cd "$(dirname "$0")/.."
shot=${RRD_SCREENSHOT:-../shared/tools/rrd-screenshot}
wait_s=${WAIT_S:-90}
[[ -x $shot ]] || { echo "make_screenshots: no rrd-screenshot at $shot (set RRD_SCREENSHOT)" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

declare -A commands=(
  [circle]="circle"                          # the paper's circle, 30 s, the twin
  [eight]="eight"                            # the paper's eight, 30 s, the twin
  [compare]="circle --compare"               # twin and analytic model, 30 s
  # the 300 N push at 10 s, the recording cut at 10.12 s: the viewer opens on the robot with
  # its nose up ~9° and its right wheel sliding sideways at ~0.8 m/s
  [push]="fault_push --duration 10.12"
)
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=(circle eight compare push)
for name in "${names[@]}"; do
  [[ -n ${commands[$name]:-} ]] || { echo "make_screenshots: unknown screenshot '$name' (circle eight compare push)" >&2; exit 2; }
  # shellcheck disable=SC2086  # the command is words on purpose
  python -m ddwmr_twin ${commands[$name]} --record "$tmp/$name.rrd" --quiet
  "$shot" "$tmp/$name.rrd" "docs/screenshot-$name.png" "$wait_s"
done
