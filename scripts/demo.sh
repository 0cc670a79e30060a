#!/usr/bin/env bash
# The main job on an embedded default: record a small synthetic session and run every stage.
set -euo pipefail
BIN="${1:-.venv/bin}"
OUT="${2:-demo}"
export HF_HUB_OFFLINE=1
rm -rf "$OUT"
mkdir -p "$OUT"
echo "== 1/6 synth: recording a synthetic tactile-rig session into $OUT/raw"
"$BIN/tacdata" synth "$OUT/raw" --task plug --task fruit --episodes 2 --seed 0 \
    --rgb-size 240x320 --tactile-size 240x320 --workers 2 --export mcap-protobuf
echo "== 2/6 ingest: raw session -> LeRobot v3.0 dataset on the visuo-tactile canvas"
"$BIN/tacdata" ingest "$OUT/raw" --out "$OUT/dataset" --view-features --tactile-video copy
"$BIN/tacdata" check "$OUT/dataset"
"$BIN/tacdata" info "$OUT/dataset"
echo "== 3/6 inspect: the same session recorded as MCAP"
"$BIN/tacdata" inspect "$OUT/raw-mcap-protobuf/2025-01-15/operator_a/episode_0000.mcap"
echo "== 4/6 phases: the Q2 contact-transition diagnostic"
"$BIN/tacdata" phases "$OUT/raw" --out "$OUT/phases"
echo "== 5/6 view: rerun recordings"
"$BIN/tacdata" view "$OUT/raw" --episode 0 --save "$OUT/view_raw_ep0.rrd"
"$BIN/tacdata" view "$OUT/dataset" --episode 1 --save "$OUT/view_dataset_ep1.rrd"
echo "== 6/6 train: TacPAC Stage 1 / Stage 2 samples from the dataset"
"$BIN/python" scripts/demo_train.py "$OUT/dataset"
echo
echo "demo outputs:"
echo "  raw session:  $OUT/raw (ground truth: $OUT/raw/ground_truth.json); as MCAP: $OUT/raw-mcap-protobuf"
echo "  dataset:      $OUT/dataset (LeRobot v3.0; canvas layout and schema in the feature entries of $OUT/dataset/meta/info.json)"
echo "  Q2 analysis:  $OUT/phases (report.md, summary.json, episodes.parquet, frames.parquet, figures)"
echo "  rerun:        $OUT/view_raw_ep0.rrd, $OUT/view_dataset_ep1.rrd"
echo "                open with: $BIN/tacdata open $OUT/view_raw_ep0.rrd (the viewer with its ffmpeg)"
