#!/usr/bin/env bash
# Fetch the real data sets the tests read (they carry no licence of their own, so the
# repository never holds a copy). Needs git and network access to GitHub.
#   bash scripts/get-test-data.sh [DIR]     # default: ../shared/data beside the repository
# Then run the tests with ONELAMP_TEST_DATA_DIR=DIR when DIR is not the default.
#
#   luxapose/        Nokia Lumia 1020 frames of the Luxapose test rig (lab11/vlc-localization):
#                    processing/samples/*.jpg; rig.json from rooms/test_rig.py (y axis flipped
#                    to x east, y north, z up), camera.json from phones/cameras/lumia_1020_back.py
#   vlpcalibration/  photodiode RSS surveys (ShawnSun95/VLPCalibration): data/RSS.txt,
#                    data/RSS_0616.txt
# rig.json and camera.json are transcribed from those Python files: docs/datasets.md has both.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
dest="${1:-$here/../shared/data}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$dest/luxapose" "$dest/vlpcalibration"
git clone -q --depth 1 https://github.com/lab11/vlc-localization "$work/lux"
cp "$work"/lux/processing/samples/*.jpg "$dest/luxapose/"
git clone -q --depth 1 https://github.com/ShawnSun95/VLPCalibration "$work/vlp"
cp "$work/vlp/data/RSS.txt" "$work/vlp/data/RSS_0616.txt" "$dest/vlpcalibration/"
echo "data in $dest; write luxapose/rig.json and camera.json from docs/datasets.md"
