#!/usr/bin/env bash
# The control PC's launch script. Builds the processes, then either runs the demo
# (`./launch.sh demo [options]`, the default) or a launch file under the supervisor
# (`./launch.sh config/pipeline.toml`): it starts the four processes, restarts any that dies, and on
# Ctrl-C stops them all and removes their shared memory.
set -euo pipefail
cd "$(dirname "$0")"
cargo build --release --workspace --bins --quiet
case "${1:-demo}" in
  demo)
    shift || true
    exec target/release/reachcast demo "$@"
    ;;
  *)
    exec target/release/supervisor "$@"
    ;;
esac
