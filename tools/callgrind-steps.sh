#!/usr/bin/env bash
# Instructions per online step, counted by callgrind: a cost that machine load does not move.
#
#   tools/callgrind-steps.sh            # every configuration, 5000 counted steps each
#   STEPS=20000 tools/callgrind-steps.sh
#
# Each configuration of the `step_instructions` bench binary (part × classes × channels) runs
# twice under `valgrind --tool=callgrind`, with N and with 2N steps after the same setup and
# warm-up; (Ir(2N) − Ir(N)) / N is one step's instructions, with loading and warm-up cancelled.
# The cases are trained natively first and loaded from a scratch folder by the counted runs, so
# valgrind replays steps and never trains. The table gives, per configuration, the multiply-adds a
# step needs at the least (the formula is in latency/benches/step_instructions.rs: projection D·d,
# per Gaussian d(d+1)/2 + d, plus the intention filter and HMM for the prediction stage) and the
# instructions spent per multiply-add.
set -euo pipefail

steps=${STEPS:-5000}
cd "$(dirname "$0")/.."

command -v valgrind >/dev/null || { echo "valgrind is not installed (apt-get install valgrind)" >&2; exit 1; }
bin=$(cargo bench --no-run -p reachcast-latency --bench step_instructions 2>&1 |
    sed -n 's/^ *Executable .*(\(.*step_instructions-[^)]*\))$/\1/p')
[[ -x $bin ]] || { echo "could not build the step_instructions bench" >&2; exit 1; }

scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT

configurations=()
for part in prediction decision both; do
    for classes in 4 8 16; do
        configurations+=("$part $classes 28")
    done
done
for classes in 4 8 16; do
    for channels in 28 64 128; do
        configurations+=("direction $classes $channels")
    done
done

# Instructions of one run of a configuration with $4 steps.
instructions() {
    local out="$scratch/callgrind.out"
    valgrind --tool=callgrind --callgrind-out-file="$out" \
        "$bin" --part "$1" --classes "$2" --channels "$3" --steps "$4" --cache "$scratch/cases" \
        >/dev/null 2>"$scratch/valgrind.log" || { cat "$scratch/valgrind.log" >&2; exit 1; }
    sed -n 's/^summary: *//p' "$out"
}

# A field of the line step_instructions prints: `field dims "$shape"`.
field() { sed -n "s/.* $1=\([^ ]*\).*/\1/p" <<<"$2"; }

printf '%-10s %7s %8s %4s %9s %9s %10s %8s\n' \
    part classes channels dims gaussians mul-adds instr/step instr/MA
for configuration in "${configurations[@]}"; do
    read -r part classes channels <<<"$configuration"
    # Natively: trains the case into the scratch folder (or loads it) and says what it is.
    shape=$("$bin" --part "$part" --classes "$classes" --channels "$channels" --steps 0 \
        --cache "$scratch/cases")
    single=$(instructions "$part" "$classes" "$channels" "$steps")
    double=$(instructions "$part" "$classes" "$channels" $((2 * steps)))
    awk -v part="$part" -v classes="$classes" -v channels="$channels" -v dims="$(field dims "$shape")" \
        -v gaussians="$(field gaussians "$shape")" \
        -v macs="$(field multiply_adds "$shape")" \
        -v single="$single" -v double="$double" -v steps="$steps" 'BEGIN {
            per_step = (double - single) / steps
            shown = (macs > 0) ? macs : "-"
            ratio = (macs > 0) ? sprintf("%.2f", per_step / macs) : "-"
            printf "%-10s %7d %8d %4d %9d %9s %10.0f %8s\n", part, classes, channels, dims,
                gaussians, shown, per_step, ratio
        }'
done
