#!/usr/bin/env bash
# sedem beside LAMMPS on the throughput scene, on the same machine, in turn:
# LAMMPS 1 rank, sedem 1 thread, LAMMPS 2 ranks, sedem 2 threads, repeated
# for several rounds so that the machine's drift hits both alike; prints each
# run's Mpart-steps/s and, per segment or window, the median over the rounds
# of each round's sedem / LAMMPS ratio.
#   bash benches/vs_lammps.sh [10k|100k|1m] [rounds]
# 10k and 100k: the four 20,000-step segments (falling, landing, compacting).
# 1m: two windows of 2,000 steps, the same input for both codes: (1) the
# falling lattice from its start; (2) a lattice of touching spheres (spacing
# 1.01 d, no jitter) compacting under gravity from its first step.
# Needs Debian's lammps (apt-get install -y lammps python3-numpy); the LAMMPS
# input is benches/settle_big_lammps.in, its log parser benches/lammps_parse.py.
set -euo pipefail
cd "$(dirname "$0")/.."
size=${1:-10k}
rounds=${2:-3}
peer=$(mktemp -d)
cp benches/settle_big_lammps.in benches/lammps_parse.py "$peer"
mkdir -p "$peer/out"
case $size in
  1m)   dims="-var nx 100 -var ny 100 -var nz 100"; seg=1; steps=2000; windows="falling touching" ;;
  100k) dims="-var nx 100 -var ny 40 -var nz 25"; seg=4; steps=20000; windows="falling" ;;
  *)    dims="-var nx 20 -var ny 20 -var nz 25"; seg=4; steps=20000; windows="falling" ;;
esac
cargo build --release --bench throughput >/dev/null 2>&1 || cargo bench --no-run --bench throughput
lammps() { # ranks window log
  local scene=""
  [ "$2" = touching ] && scene="-var sp 1.01 -var jit 0.0"
  local args="-in settle_big_lammps.in $dims $scene -var nsteps $steps -var nseg $seg -log $3 -screen none"
  if [ "$1" = 1 ]; then (cd "$peer" && lmp $args); else (cd "$peer" && mpirun --allow-run-as-root -np "$1" lmp $args); fi
}
for round in $(seq "$rounds"); do
  w=0
  for window in $windows; do
    w=$((w + 1))
    for np in 1 2; do
      lammps "$np" "$window" "out/log.$round.${np}p.w$w"
      extra=""; [ "$window" = touching ] && extra=touching
      # Window w's rows are numbered as its segments after the earlier windows'.
      cargo bench --bench throughput -- "$size" "$seg" "$np" "$steps" $extra 2>/dev/null | grep -E '^ *[0-9]' |
        awk -v off=$(( (w - 1) * seg )) '{ $3 = $3 + off; print }' >> "$peer/out/sedem.$round.$np"
    done
  done
done
echo "LAMMPS:"
/usr/bin/python3 "$peer/lammps_parse.py" "$peer"/out/log.*p.w* | tee "$peer/out/lammps.txt"
echo "sedem (N threads seg steps wall Mpart-steps/s contacts integrate neighbours contacts B/part-step):"
cat "$peer"/out/sedem.*
/usr/bin/python3 - "$peer/out" "$rounds" "$seg" <<'PY'
import re, statistics, sys
out, rounds, per_window = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
lammps = {}
for line in open(f"{out}/lammps.txt").read().splitlines()[1:]:
    f = line.split()
    m = re.search(r"log\.(\d+)\.(\d)p\.w(\d+)", f[0])
    lammps[(int(m[1]), int(m[2]), (int(m[3]) - 1) * per_window + int(f[1]))] = float(f[7])
print("\nsegment  threads  LAMMPS (median)  sedem (median)  ratio per round              median ratio")
for np in (1, 2):
    segs = sorted({s for (_, n, s) in lammps if n == np})
    for s in segs:
        ours, theirs, ratios = [], [], []
        for r in range(1, rounds + 1):
            row = [l.split() for l in open(f"{out}/sedem.{r}.{np}") if int(l.split()[2]) == s][0]
            ours.append(float(row[5]))
            theirs.append(lammps[(r, np, s)])
            ratios.append(ours[-1] / theirs[-1])
        listed = " ".join(f"{x:.2f}" for x in ratios)
        print(f"{s:7d}  {np:7d}  {statistics.median(theirs):15.1f}  {statistics.median(ours):14.1f}  "
              f"{listed:27s}  {statistics.median(ratios):.2f}")
PY
