#!/usr/bin/env python3
"""How much the reference lines change between refinement levels.

    foam-cases/obstacle-bodyfitted/compare-levels.py

For each pair of consecutive levels stored in reference/level-N/, prints the
max and rms change of u_x on each line (same sample points on both levels),
relative to the inflow velocity 1: the convergence of the reference.
"""
import pathlib

here = pathlib.Path(__file__).resolve().parent
levels = sorted(
    (int(d.name.split("-")[1]), d) for d in (here / "reference").glob("level-*") if any(d.glob("*.xy"))
)


def ux(path):
    return [float(line.split()[1]) for line in path.read_text().splitlines() if line.strip()]


for (la, da), (lb, db) in zip(levels, levels[1:]):
    print(f"level {la} -> {lb}:")
    for f in sorted(db.glob("*.xy")):
        a, b = ux(da / f.name), ux(f)
        if len(a) != len(b):
            print(f"  {f.stem}: {len(a)} vs {len(b)} samples, not comparable")
            continue
        d = [abs(x - y) for x, y in zip(a, b)]
        rms = (sum(x * x for x in d) / len(d)) ** 0.5
        print(f"  {f.stem:28} max |du_x| {max(d):.3e}  rms {rms:.3e}")
