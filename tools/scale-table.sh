#!/usr/bin/env bash
# The scale table of the README (issue: swarms beyond four): for L = 3
# (the paper's route) and L = 8, 16, 32 (the search pattern, each UAV ranging
# to its 6 nearest within 10 km), DGCC-AKF in the local-state mode (and in
# the global-state mode where it runs, L <= 8): mean 3D error and ANEES
# after convergence (5 replay Monte Carlo runs), per-UAV epoch time over the wire
# (dgcc swarm, f32, pooled p50), and the frame size.
# Usage: tools/scale-table.sh [EPOCHS] (default 1500); needs
# `cargo build --release -p dgcc-host`. Writes into ${OUT:-/tmp/dgcc-scale}.
set -euo pipefail
epochs="${1:-1500}"
out="${OUT:-/tmp/dgcc-scale}"
dgcc="$(cd "$(dirname "$0")/.." && pwd)/target/release/dgcc"
mkdir -p "$out"
printf '| L | mode | mean 3D error (m) | ANEES [95 %% band] | per-UAV epoch p50 (us, f32, over the wire) |\n|---|---|---:|---:|---:|\n'
for l in 3 8 16 32; do
    ds="$out/ds-$l"
    if [[ $l == 3 ]]; then
        "$dgcc" simulate --scenario exp1 --epochs "$epochs" --seed 1 --out "$ds" >/dev/null
    else
        "$dgcc" simulate --scenario exp1 --uavs "$l" --pattern search --epochs "$epochs" --seed 1 --out "$ds" >/dev/null
    fi
    for mode in global local; do
        [[ $mode == global && $l -gt 8 ]] && continue
        r="$out/run-$l-$mode"
        "$dgcc" run "$ds" --algo dgcc-akf --mode "$mode" --mc 5 --out "$r" >/dev/null 2>&1
        err=$(python3 - "$r/summary.csv" <<'PY'
import csv, sys
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r['uav'] == 'all' and r['period'] == 'post-convergence']
print(f"{float(rows[0]['mean_m']):.3f}" if rows else 'n/a')
PY
)
        anees=$(python3 - "$r/consistency.csv" <<'PY'
import csv, sys
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r['uav'] == 'all' and r['period'] == 'post-convergence']
r = rows[0] if rows else None
print(f"{float(r['anees']):.2f} [{float(r['anees_lo95']):.2f}, {float(r['anees_hi95']):.2f}]" if r else 'n/a')
PY
)
        p50=$("$dgcc" swarm "$ds" --algo dgcc-akf --mode "$mode" --scalar f32 | awk '$1 == "all" {print $3 * 1000}')
        printf '| %s | %s | %s | %s | %s |\n' "$l" "$mode" "$err" "$anees" "$p50"
    done
done
