#!/usr/bin/env bash
# Features beyond the paper on the real two-Myo recordings, by blocked cross-validation with the
# scikit-learn peer: see tools/reference/feature_study.py. Prints a Markdown table (~2 min).
#
#     pip install -r tools/reference/requirements.txt
#     tools/reference/feature_study.sh [DATA]
set -euo pipefail
cd "$(dirname "$0")/../.."
data="${1:-../shared/data/myo-reaching-5dir}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cargo run --quiet --release -p reachcast-evaluation --example segmented_frames -- "$data" "$work"
"${PYTHON:-python3}" tools/reference/feature_study.py "$data" "$work"
