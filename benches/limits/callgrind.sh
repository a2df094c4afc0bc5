#!/usr/bin/env bash
# Instructions per step of springbench's step through `run` (run loop included) and of
# each method's limit kernel (benches/limits/kernels.rs), counted by callgrind on one
# thread: Ir(2S steps) − Ir(S steps), divided by S, so that the setup (scene, integrator,
# factorisation, the run's initial checks) cancels. docs/performance.md, "Limits".
#
#     benches/limits/callgrind.sh [SCENE...]     default: rope-1000 (≈ 1 min)
#
# Larger scenes are slow under valgrind: each `core` count repeats the run's start-up
# (the exact equilibrium of the divergence rule), ≈ 10 min for one method at
# rope-100000 and > 15 min for one run at cloth-100x100 on the loaded 2-core machine.
# Needs valgrind and `cargo build --release --example limits`.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=target/release/examples/limits
[ -x "$bin" ] || { echo "callgrind.sh: build first: cargo build --release --example limits" >&2; exit 1; }
command -v valgrind >/dev/null || { echo "callgrind.sh: needs valgrind" >&2; exit 1; }
scenes=("$@")
[ ${#scenes[@]} -gt 0 ] || scenes=(rope-1000)
methods=(pbd xpbd fast-mass-spring admm-pd vbd symplectic-euler backward-euler)

# Instructions of `limits count LABEL SCENE WHO N`.
count() {
    RAYON_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" count "$@" 2>&1 |
        sed -n 's/^==[0-9]*== Collected : \([0-9]*\)$/\1/p'
}

printf '%-17s %-14s %14s %14s %7s\n' method scene core_Ir/step limit_Ir/step ratio
for scene in "${scenes[@]}"; do
    case "$scene" in rope-1000) s=10 ;; *) s=2 ;; esac
    for m in "${methods[@]}"; do
        per=()
        for who in core limit; do
            a=$(count "$m" "$scene" "$who" "$s")
            b=$(count "$m" "$scene" "$who" $((2 * s)))
            per+=($(((b - a) / s)))
        done
        printf '%-17s %-14s %14d %14d %7.2f\n' "$m" "$scene" "${per[0]}" "${per[1]}" \
            "$(echo "${per[0]} / ${per[1]}" | bc -l)"
    done
done
