#!/usr/bin/env bash
# A study by the scikit-learn peer beside reachcast's frames and segmented movements of a real
# dataset; prints Markdown tables. `feature`: features beyond the paper on the two-Myo recordings,
# by blocked cross-validation (tools/reference/feature_study.py, ~2 min). `rosbag`: what carries
# the direction in the rosbags, and what names only the recording
# (tools/reference/rosbag_study.py, ~30 min on 2 cores).
#
#     pip install -r tools/reference/requirements.txt
#     tools/reference/study.sh feature|rosbag [DATA]
set -euo pipefail
cd "$(dirname "$0")/../.."
case "${1:-}" in
    feature) default=../shared/data/myo-reaching-5dir ;;
    rosbag) default=../shared/data/myo-franka-9dir ;;
    *) echo "usage: $0 feature|rosbag [DATA]" >&2; exit 2 ;;
esac
data="${2:-$default}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cargo run --quiet --release -p reachcast-evaluation --example segmented_frames -- "$data" "$work"
"${PYTHON:-python3}" "tools/reference/$1_study.py" "$data" "$work"
