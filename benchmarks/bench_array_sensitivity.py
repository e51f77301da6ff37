"""How F and F0 of the chain on the magnet array depend on what is not known exactly (issue 20).

The tall magnet (D = 10 mm, H = 42.94 mm), the paper's 5-bead chain, both polarities; one input
varied at a time from the nominal (steel-440C class curve J_s 1.35 T, mu_i 850; B_r = 1.37 T;
touching on Hertz flats): the steel's initial permeability mu_i 50-1000 and saturation J_s
1.2-1.6 T, B_r +-2 %, a coating gap 10 and 30 um, D +-0.1 mm. Each entry is one cached
``array_force_table`` entry, so a rerun prints from the cache.

    python benchmarks/bench_array_sensitivity.py [--level 1.0] [--beads 5] [--workers 2]

Prints one row per variant: F, F0 and their change from the nominal, with the entries' error
estimates, and the wall time.
"""

import argparse
import time

from femgran.fem.magnetostatics import FrohlichCurve
from femgran.fem.magnetostatics.array_table import array_force_table

D, H = 10e-3, 42.94e-3
NOMINAL = dict(Br_T=1.37, bead_bh=FrohlichCurve(1.35, 850.0), gap=0.0)
VARIANTS = [
    ("nominal", {}, D),
    ("mu_i 50", {"bead_bh": FrohlichCurve(1.35, 50.0)}, D),
    ("mu_i 200", {"bead_bh": FrohlichCurve(1.35, 200.0)}, D),
    ("mu_i 1000", {"bead_bh": FrohlichCurve(1.35, 1000.0)}, D),
    ("J_s 1.2 T", {"bead_bh": FrohlichCurve(1.2, 850.0)}, D),
    ("J_s 1.6 T", {"bead_bh": FrohlichCurve(1.6, 850.0)}, D),
    ("B_r -2 %", {"Br_T": 1.37 * 0.98}, D),
    ("B_r +2 %", {"Br_T": 1.37 * 1.02}, D),
    ("gap 10 um", {"gap": 10e-6}, D),
    ("gap 30 um", {"gap": 30e-6}, D),
    ("D -0.1 mm", {}, D - 0.1e-3),
    ("D +0.1 mm", {}, D + 0.1e-3),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--level", type=float, default=1.0)
    ap.add_argument("--beads", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    rows = {}
    t0 = time.perf_counter()
    for name, change, d in VARIANTS:
        kw = {**NOMINAL, **change}
        t = time.perf_counter()
        tab = array_force_table([d], [H], beads=args.beads, level=args.level, workers=args.workers, progress=False,
                                **kw)
        rows[name] = (tab, time.perf_counter() - t)
    print(f"F and F0 of {args.beads} beads on D x H = {D * 1e3:g} x {H * 1e3:g} mm magnets, level {args.level:g} "
          f"({time.perf_counter() - t0:.0f} s in all; cached entries cost nothing)")
    for p, pol in enumerate(("alternating", "equal")):
        nom = rows["nominal"][0]
        F_n, F0_n = float(nom.F_N[p, 0, 0]), float(nom.F0_N[p, 0, 0])
        print(f"\n{pol} polarity")
        print("| variant | F [N] | dF | F0 [N] | dF0 | F err | F0 err | wall [s] |")
        print("|---|---|---|---|---|---|---|---|")
        for name, (tab, wall) in rows.items():
            F, F0 = float(tab.F_N[p, 0, 0]), float(tab.F0_N[p, 0, 0])
            print(f"| {name} | {F:.3f} | {F / F_n - 1:+.1%} | {F0:+.3f} | {F0 / F0_n - 1:+.1%} | "
                  f"{float(tab.F_error_estimate_rel[p, 0, 0]):.1e} | {float(tab.F0_error_estimate_rel[p, 0, 0]):.1e} "
                  f"| {wall:.0f} |")


if __name__ == "__main__":
    main()
