#!/bin/sh
# Builds the body-fitted reference of foam-cases/cylinder-box at LEVEL
# (1: the stored reference; 0: half the cells in each direction, 2: twice):
# blockMesh, checkMesh, simpleFoam in runs/level-LEVEL/, then copies the
# sampled lines and the drag into reference/level-LEVEL/.
set -eu
LEVEL=${1:-1}
HERE=$(cd "$(dirname "$0")" && pwd)
RUN="$HERE/runs/level-$LEVEL"
export FOAM_ETC=${FOAM_ETC:-/usr/share/openfoam/etc} WM_PROJECT_DIR=${WM_PROJECT_DIR:-/usr/share/openfoam}
rm -rf "$RUN"; mkdir -p "$RUN"
cp -r "$HERE/0" "$HERE/constant" "$HERE/system" "$RUN/"
f=$(python3 -c "print(2 ** ($LEVEL - 1))")
python3 - "$RUN/system/level" "$f" <<'PY'
import sys
path, f = sys.argv[1], float(sys.argv[2])
n = lambda v: max(1, round(v * f))
open(path, "w").write(
    f"nt {n(40)};  nr {n(30)};  grading 0.2;  nxIn {n(60)};  nxOut {n(140)};  nyOut {n(40)};\n")
PY
cd "$RUN"
start=$(date +%s)
blockMesh > log.blockMesh 2>&1
checkMesh > log.checkMesh 2>&1 || true
simpleFoam > log.simpleFoam 2>&1
end=$(date +%s)
last=$(ls -d [0-9]* | sort -n | tail -1)
OUT="$HERE/reference/level-$LEVEL"
mkdir -p "$OUT"
cp postProcessing/lines/"$last"/*.xy "$OUT/"
# Drag per unit length: the x force (pressure + viscous) over the depth 0.1.
python3 - "$RUN" "$OUT" "$last" "$((end - start))" <<'PY'
import glob, re, sys
run, out, last, secs = sys.argv[1:]
f = sorted(glob.glob(run + "/postProcessing/forces/*/force.dat"))[-1]
rows = [l.split() for l in open(f) if not l.startswith("#")]
vals = [float(re.sub(r"[()]", "", x)) for x in rows[-1][1:4]]
cells = re.search(r"cells:\s+(\d+)", open(run + "/log.checkMesh").read()).group(1)
ok = "Mesh OK" in open(run + "/log.checkMesh").read()
it = last
open(out + "/summary.txt", "w").write(
    f"cells {cells}\ncheckMesh {'OK' if ok else 'FAILED'}\niterations {it}\n"
    f"drag_per_length {vals[0] / 0.1:.10g}\nlift_per_length {vals[1] / 0.1:.10g}\nwall_seconds {secs}\n")
PY
cat "$OUT/summary.txt"
