#!/usr/bin/env bash
# The main job on an embedded default: record a small synthetic session and run every stage.
set -euo pipefail
BIN="${1:-.venv/bin}"
OUT="${2:-demo}"
export HF_HUB_OFFLINE=1
rm -rf "$OUT"
mkdir -p "$OUT"
echo "== 1/1 synth: recording a synthetic tactile-rig session into $OUT/raw"
"$BIN/tacdata" synth "$OUT/raw" --task plug --task fruit --episodes 2 --seed 0 --rgb-size 240x320 --tactile-size 240x320 --workers 2
echo
echo "demo outputs:"
echo "  raw session:   $OUT/raw (ground truth: $OUT/raw/ground_truth.json)"
