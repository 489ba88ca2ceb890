#!/usr/bin/env bash
# Builds the body-fitted reference of foam-cases/obstacle at one refinement
# level and stores its sampled lines at t = 0.5:
#
#   foam-cases/obstacle-bodyfitted/make-reference.sh LEVEL [NP]
#
# blockMesh (the paper's 96x32x32 channel) -> snappyHexMesh (the cylinder
# of the beam's radius, surface cells h = (1/32) / 2^LEVEL) -> checkMesh ->
# pimpleFoam to t = 0.5 -> the four reference lines, copied to
# reference/level-LEVEL/*.xy (columns: coordinate along the line, Ux, Uy,
# Uz). The run itself happens in runs/level-LEVEL (not kept in git), with
# logs; mesh size and wall times go to reference/level-LEVEL/summary.txt.
# NP > 1 runs decomposePar + mpirun (OpenMPI as root needs its two
# OMPI_ALLOW_RUN_AS_ROOT variables; set here).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
level="${1:?usage: make-reference.sh LEVEL [NP]}"
np="${2:-1}"
export FOAM_ETC="${FOAM_ETC:-/usr/share/openfoam/etc}"
export WM_PROJECT_DIR="${WM_PROJECT_DIR:-/usr/share/openfoam}"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
run="$here/runs/level-$level"
out="$here/reference/level-$level"
rm -rf "$run"
mkdir -p "$run" "$out"
cp -r "$here/0" "$here/constant" "$here/system" "$run/"
band=$(( level < 4 ? level : 4 ))
sed -i -e "s/^level [0-9]*;/level $level;/" -e "s/^levelBand [0-9]*;/levelBand $band;/" "$run/system/snappyHexMeshDict"
cd "$run"
step() { local name=$1; shift; local t0; t0=$(date +%s.%N); "$@" > "log.$name" 2>&1 || { echo "make-reference.sh: $name failed, see $run/log.$name" >&2; tail -20 "log.$name" >&2; exit 1; }; echo "$name $(echo "$(date +%s.%N) - $t0" | bc) s" >> times.txt; }
: > times.txt
step blockMesh blockMesh
step snappyHexMesh snappyHexMesh -overwrite
step checkMesh checkMesh
if [ "$np" -gt 1 ]; then
    cat > system/decomposeParDict <<DICT
FoamFile { version 2.0; format ascii; class dictionary; object decomposeParDict; }
numberOfSubdomains $np;
method simple;
simpleCoeffs { n ($np 1 1); delta 0.001; }
DICT
    step decomposePar decomposePar
    step pimpleFoam mpirun -np "$np" pimpleFoam -parallel
    step reconstructPar reconstructPar -latestTime
else
    step pimpleFoam pimpleFoam
fi
last="$(ls -d postProcessing/lines/*/ | sort -g -t/ -k3 | tail -n 1)"
# A sample point on a processor boundary is written once per processor
# (its coordinate may differ in the 10th digit): keep the first line of
# each coordinate rounded to 1e-6.
for f in "$last"/*.xy; do awk '{ k = sprintf("%.6f", $1) } !seen[k]++' "$f" > "$out/$(basename "$f")"; done
{
    echo "level $level: cells within 0.01 of the cylinder h = 1/32 / 2^$level, within 0.02 at levelBand $band, within 0.06 at levelNear $(sed -n 's/^levelNear \([0-9]*\);/\1/p' system/snappyHexMeshDict)"
    grep -E '^ *(cells|points|faces):' log.checkMesh | sed 's/^ */mesh /'
    grep -E 'Mesh OK|Failed [0-9]+ mesh checks' log.checkMesh | head -n 1
    echo "sampled at t = $(basename "$last")"
    echo "wall times on $(nproc) cores, np = $np:"
    cat times.txt
} > "$out/summary.txt"
cat "$out/summary.txt"
