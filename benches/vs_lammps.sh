#!/usr/bin/env bash
# sedem beside LAMMPS on the throughput scene, on the same machine at the
# same time: LAMMPS 1 rank, sedem 1 thread, LAMMPS 2 ranks, sedem 2 threads.
#   bash benches/vs_lammps.sh [10k|100k]
# Needs Debian's lammps (apt-get install -y lammps python3-numpy) and the
# peer scripts in ../shared/peers/lammps.
set -euo pipefail
cd "$(dirname "$0")/.."
size=${1:-10k}
peer=$(mktemp -d)
cp -r ../shared/peers/lammps/. "$peer"
chmod -R u+w "$peer"
mkdir -p "$peer/out"
case $size in
  100k) dims="-var nx 100 -var ny 40 -var nz 25"; seg=1 ;;
  *)    dims="-var nx 20 -var ny 20 -var nz 25"; seg=4 ;;
esac
cargo build --release --bench throughput >/dev/null 2>&1 || cargo bench --no-run --bench throughput
(cd "$peer" && lmp -in settle_big.in $dims -var nsteps 20000 -var nseg $seg -log out/log.1p -screen none)
cargo bench --bench throughput -- "$size" "$seg" | tee "$peer/out/sedem.txt"
(cd "$peer" && mpirun --allow-run-as-root -np 2 lmp -in settle_big.in $dims -var nsteps 20000 -var nseg $seg -log out/log.2p -screen none)
echo "LAMMPS:"
/usr/bin/python3 "$peer/bench_parse.py" "$peer/out/log.1p" "$peer/out/log.2p"
