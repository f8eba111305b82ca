#!/usr/bin/env bash
# The paper's column to t = 1 s: LAMMPS (dt = 1e-8 s, 1e8 steps, one core)
# beside `sedem verify column` (auto step, then the same fixed step), with
# the largest relative error of the ten equilibrium overlaps for each.
#   bash benches/column_vs_lammps.sh
# Needs Debian's lammps (apt-get install -y lammps).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release >/dev/null 2>&1
work=$(mktemp -d)
start=$(date +%s.%N)
(cd "$work" && lmp -in "$OLDPWD/benches/column_lammps.in" -log log.lammps -screen none)
lammps_wall=$(echo "$(date +%s.%N) - $start" | bc)
python3 - "$work/log.lammps" "$lammps_wall" <<'PY'
import sys, math
m = 2500 * 4 / 3 * math.pi * 5e-5**3
w = m * 9.81
def h(load, r_star):
    return (load / (1e11 * math.sqrt(r_star))) ** (2 / 3) / 1e-4
exact = [h(10 * w, 5e-5)] + [h((10 - k) * w, 2.5e-5) for k in range(1, 10)]
sim = {}
for line in open(sys.argv[1]):
    if line.startswith("OVERLAP"):
        _, k, v = line.split()
        sim[int(k)] = float(v)
err = max(abs(sim[k] / exact[k] - 1) for k in range(10))
print(f"LAMMPS dt=1e-8: wall {float(sys.argv[2]):.1f} s, max rel. error of the overlaps {err:.2e}")
PY
for dt in auto 1e-8; do
  args=(); [ "$dt" = auto ] || args=(--dt "$dt")
  ./target/release/sedem verify column "${args[@]}" | awk -v dt="$dt" '
    / h\/d / { e = $(NF-2); if (e + 0 > max) max = e + 0 }
    /^wall time/ { wall = $3 }
    END { printf "sedem  dt=%s: wall %.1f s, max rel. error of the overlaps %.2e\n", dt, wall, max }'
done
