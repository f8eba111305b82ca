#!/usr/bin/env bash
# sedem on MPI ranks beside LAMMPS on MPI ranks: the settle scene
# (cases/settle_big.toml scaled as benches/common/settle_scene.rs scales it:
# 100 x 40 x 25 = 10^5 or 100^3 = 10^6 spheres on a jittered lattice of
# spacing 1.1 d falling onto a floor), the same input for both codes
# (benches/settle_big_lammps.in), one thread per rank, in turn: LAMMPS 1
# rank, sedem 1 rank, LAMMPS 2 ranks, sedem 2 ranks, for several rounds so
# that the machine's drift hits both alike. Prints each run's
# Mpart-steps/s, and the medians over the rounds of each round's
# sedem / LAMMPS ratio at 1 and 2 ranks, of sedem's parallel efficiency
# (2-rank rate / (2 x 1-rank rate)), and of the bytes and messages a sedem
# rank sent per step (summary.json's `ranks` section).
#   bash benches/mpi_vs_lammps.sh [100k|1m|both] [rounds] [steps]
# Needs Debian's lammps and Open MPI (apt-get install -y lammps openmpi-bin).
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=${1:-both}
rounds=${2:-3}
[ "$sizes" = both ] && sizes="100k 1m"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
cargo build --release --bin sedem >/dev/null 2>&1
peer=$(mktemp -d)
cp benches/settle_big_lammps.in "$peer"
results="$peer/results.txt"
for size in $sizes; do
  case $size in
    1m) n=(100 100 100); steps=${3:-1000} ;;
    *)  n=(100 40 25); steps=${3:-10000} ;;
  esac
  a=1.1e-4
  max=$(python3 -c "print(f'[{${n[0]}*$a:.6e},{${n[1]}*$a:.6e},{(${n[2]}+2)*$a:.6e}]')")
  end=$(python3 -c "print(f'{$steps*5e-7:.6e}')")
  for round in $(seq "$rounds"); do
    for np in 1 2; do
      log="$peer/log.$size.$round.$np"
      args="-in settle_big_lammps.in -var nx ${n[0]} -var ny ${n[1]} -var nz ${n[2]} -var nsteps $steps -var nseg 1 -log $log -screen none"
      if [ "$np" = 1 ]; then (cd "$peer" && lmp $args); else (cd "$peer" && mpirun -np "$np" lmp $args); fi
      lammps=$(python3 -c "
import re,sys
t=open('$log').read(); m=re.search(r'Loop time of ([\d.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms',t)
print(int(m[4])*int(m[3])/float(m[1])/1e6)")
      out="$peer/sedem.$size.$round.$np"
      launch=""; [ "$np" -gt 1 ] && launch="mpirun -n $np"
      $launch target/release/sedem run cases/settle_big.toml --out "$out" --force --quiet --threads 1 \
        --set "particles[0].counts=[${n[0]},${n[1]},${n[2]}]" --set "domain.max=$max" \
        --set "run.end_time=$end" --set "run.output_interval=$end" >/dev/null
      read -r rate bytes messages < <(python3 -c "
import json; s=json.load(open('$out/summary.json')); r=s['ranks'] or {}
b=r.get('bytes_per_step') or {'mean':0}; m=r.get('messages_per_step') or {'mean':0}
print(s['particle_steps_per_s']/1e6, b['mean'], m['mean'])")
      echo "$size $round $np $lammps $rate $bytes $messages" | tee -a "$results"
    done
  done
done
python3 - "$results" <<'PY'
import sys, statistics as st
rows = [l.split() for l in open(sys.argv[1])]
print("\nsize  ranks  LAMMPS Mps  sedem Mps  sedem/LAMMPS  sedem efficiency  bytes/step/rank  messages/step/rank  (medians over rounds)")
for size in dict.fromkeys(r[0] for r in rows):
    by = {}
    for s, rnd, np, lam, sed, b, m in rows:
        if s == size:
            by.setdefault(rnd, {})[int(np)] = (float(lam), float(sed), float(b), float(m))
    for np in (1, 2):
        ratio = st.median(v[np][1] / v[np][0] for v in by.values())
        eff = st.median(v[np][1] / (np * v[1][1]) for v in by.values())
        print(f"{size:5s} {np:5d} {st.median(v[np][0] for v in by.values()):11.1f} {st.median(v[np][1] for v in by.values()):10.1f}"
              f" {ratio:13.2f} {eff:17.2f} {st.median(v[np][2] for v in by.values()):16.0f} {st.median(v[np][3] for v in by.values()):19.1f}")
PY
