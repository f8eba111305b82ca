#!/usr/bin/env bash
# What the full contact model costs in sedem and in LAMMPS, side by side on
# the same machine: the throughput scene settles for 20 ms frictionless, with
# Mindlin friction alone and with every law (JKR adhesion, Mindlin, rolling
# resistance), in each code (LAMMPS: benches/settle_laws_lammps.in, 1 rank;
# sedem: `cargo bench --bench contact_laws -- settling`, 1 thread), in turn,
# for several rounds. Prints each run and, per law set, the medians over the
# rounds of each round's cost relative to the same code's frictionless run and
# of sedem's speed relative to LAMMPS's.
#   bash benches/laws_vs_lammps.sh [rounds]
# Needs Debian's lammps (apt-get install -y lammps).
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-2}
out=$(mktemp -d)
cargo build --release --bench contact_laws >/dev/null 2>&1 || cargo bench --no-run --bench contact_laws
for round in $(seq "$rounds"); do
  for laws in frictionless mindlin full; do
    lmp -in benches/settle_laws_lammps.in -var laws "$laws" -log "$out/log.$round.$laws" -screen none >/dev/null
  done
  cargo bench --bench contact_laws -- settling 2>/dev/null > "$out/sedem.$round"
done
/usr/bin/python3 - "$out" "$rounds" <<'PY'
import re, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
names = {"frictionless": "frictionless", "mindlin": "+ sliding friction", "full": "+ JKR (all laws)"}
rows = {}  # (round, code, laws) -> (wall s, contacts)
for r in range(1, rounds + 1):
    for laws in names:
        log = open(f"{out}/log.{r}.{laws}").read()
        loops = [float(x) for x in re.findall(r"Loop time of ([\d.eE+-]+)", log)]
        contacts = [float(x) for x in re.findall(r"contacts_end=([\d.]+)", log)]
        rows[(r, "LAMMPS", laws)] = (sum(loops), statistics.mean(contacts))
    for line in open(f"{out}/sedem.{r}"):
        for laws, name in names.items():
            if line[:20].strip() == name:
                wall, entries = line[20:].split()[:2]
                rows[(r, "sedem", laws)] = (float(wall), float(entries))
print("round  code    laws           wall [s]  contacts (LAMMPS: pairs at each ms's end, mean; sedem: entries per step)")
for (r, code, laws), (wall, contacts) in sorted(rows.items()):
    print(f"{r:5d}  {code:6s}  {laws:13s}  {wall:8.2f}  {contacts:8.0f}")
med = lambda xs: statistics.median(xs)
print("\nlaws           LAMMPS x frictionless  sedem x frictionless  sedem speed / LAMMPS speed (per round)")
for laws in names:
    own = {c: [rows[(r, c, laws)][0] / rows[(r, c, "frictionless")][0] for r in range(1, rounds + 1)]
           for c in ("LAMMPS", "sedem")}
    speed = [rows[(r, "LAMMPS", laws)][0] / rows[(r, "sedem", laws)][0] for r in range(1, rounds + 1)]
    listed = " ".join(f"{x:.2f}" for x in speed)
    print(f"{laws:13s}  {med(own['LAMMPS']):21.2f}  {med(own['sedem']):20.2f}  {med(speed):.2f} ({listed})")
PY
