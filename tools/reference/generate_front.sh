#!/usr/bin/env bash
# Regenerates tools/reference/fixtures/front.json and front-log-posteriors.json: the scikit-learn
# peer's grid, front and accuracy along the movement, with the evidence summed from posteriors (the
# paper's) and from log posteriors, on a simulated subject's movements, in the folds reachcast
# tests them in (evaluation/tests/peer.rs builds the same subject and compares); then
# fixtures/plateau.json, the selection on a plateau of that log-posterior grid.
#
#     pip install -r tools/reference/requirements.txt
#     tools/reference/generate_front.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
# The subject: 4 classes, 2 sessions of 5 repetitions, seed 3, stratified folds (as evaluation/tests/peer.rs).
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cargo run --quiet --release -p reachcast-evaluation --example peer_movements -- 4 2 5 3 stratified "$work/movements.csv"
"${PYTHON:-python3}" tools/reference/front_peer.py "$work/movements.csv" tools/reference/fixtures/front.json --confidence 0.95
"${PYTHON:-python3}" tools/reference/front_peer.py "$work/movements.csv" tools/reference/fixtures/front-log-posteriors.json --confidence 0.95 --evidence log-posteriors
"${PYTHON:-python3}" tools/reference/plateau_peer.py
