#!/usr/bin/env bash
# The control PC's launch script. Builds the processes, then:
#   ./launch.sh demo [options]        the demo on the simulator (the default)
#   ./launch.sh bench [options]       latency benchmark of the chain (`latency --help`)
#   ./launch.sh record [options]      cue the operator through a training session and write it
#                                     (`reachcast record --help`; the simulator follows by default)
#   ./launch.sh verify [BUDGET]       bring-up check: 3 s of the chain at 100 Hz; exits 1, naming the
#                                     stage, when a per-step p99.9 exceeds BUDGET (default 3ms)
#   ./launch.sh config/pipeline.toml  the bring-up check, then the launch file under the supervisor:
#                                     it starts the four processes, restarts any that dies, and on
#                                     Ctrl-C stops them all and removes their shared memory
#
# REACHCAST_MYO=1 builds the sensor with Bluetooth (`--source myo`, two live Myo armbands).
set -euo pipefail
cd "$(dirname "$0")"
features=()
if [ "${REACHCAST_MYO:-0}" = 1 ]; then
  features=(--features reachcast-publishers/myo-ble)
fi
cargo build --release --workspace --bins --quiet ${features[@]+"${features[@]}"}
verify() {
  target/release/latency --paced 3 --quiet --out target/reachcast-latency/verify --verify "${1:-3ms}"
}
case "${1:-demo}" in
  demo)
    shift || true
    exec target/release/reachcast demo "$@"
    ;;
  bench)
    shift
    exec target/release/latency "$@"
    ;;
  record)
    shift
    exec target/release/reachcast record "$@"
    ;;
  verify)
    shift
    verify "${1:-3ms}"
    ;;
  *)
    verify 3ms
    exec target/release/supervisor "$@"
    ;;
esac
