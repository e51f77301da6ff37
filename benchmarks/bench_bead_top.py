"""The magnet's top variants (free, bead-mass, bead-bonded): f_flex1 against DOF and wall time.

1. The 10 x 4 mm clamped magnet, each top variant at three mesh sizes (ratio 1.5,
   the coarsest the default): f_flex1, DOF, wall time (mesh from the cache +
   assembly + tie + solve), observed order p from the three levels, the extrapolated
   value (Richardson with that p) and the default level's error against it.
2. The bond-radius sweep of the bonded bead, 1-5 mm (5 mm = the whole face), at the
   default mesh.
3. The convention search (femgran.study.conventions.paper_convention) per variant:
   D reproducing 22.7 kHz for the 4 mm magnet, H_tall reproducing 3.4 kHz there.

    python benchmarks/bench_bead_top.py [--skip-search] [--fine]

``--fine`` adds a fourth, finer level (h / 3.4) to part 1 (about 5e5 DOF).
"""

import argparse
import time

import numpy as np

from femgran.study.conventions import VARIANTS, paper_convention
from femgran.fem.convergence import richardson
from femgran.fem.magnet import MagnetSpec, build_magnet
from femgran.fem.modes import solve_modes


def solve(spec):
    t0 = time.perf_counter()
    model, _ = build_magnet(spec)
    modes = solve_modes(model, 6)
    return modes.first_flexural_Hz(), model.ndof, time.perf_counter() - t0


def convergence(top, levels, ratio=1.5):
    """The default mesh and ``levels - 1`` finer ones (h / 1.5^i): coarser levels are pre-asymptotic
    for the 4 mm magnet (h ~ H/2: observed orders 0.1-0.7)."""
    h0 = MagnetSpec(height=4e-3).cylinder().mesh_size
    hs = [h0 / ratio ** i for i in range(levels)]  # the default first, then finer
    rows = []
    for h in hs:
        f, ndof, wall = solve(MagnetSpec(height=4e-3, top=top, mesh_size=h))
        rows.append((h, ndof, wall, f))
        print(f"  {top:<12} h = {h * 1e3:6.3f} mm  {ndof:7d} DOF  {wall:6.1f} s  f_flex1 = {f:11.2f} Hz", flush=True)
    f_ext, p = richardson(np.array([r[0] for r in rows]), np.array([r[3] for r in rows]))
    err = abs(rows[0][3] / f_ext - 1)  # the default level's error against the extrapolation
    print(f"  {top:<12} observed order p = {p:.2f}; default level's error {err:.1e}; "
          f"extrapolated {f_ext:.1f} Hz", flush=True)
    return rows, p, err, f_ext


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-search", action="store_true")
    ap.add_argument("--fine", action="store_true", help="a fourth, finer level")
    args = ap.parse_args()
    t_all = time.perf_counter()
    print("1. clamped D 10 x H 4 mm magnet, bead 15.875 mm steel 440C (whole face bonded)")
    summary = {}
    for top in ("free", "bead-mass", "bead-bonded"):
        summary[top] = convergence(top, 4 if args.fine else 3)
    print("\n  top           f_flex1 (default h)   its error        extrapolated")
    for top, (rows, p, err, f_ext) in summary.items():
        print(f"  {top:<12} {rows[0][3]:14.1f} Hz   {err:14.1e}   {f_ext:12.1f} Hz (p = {p:.2f})")

    print("\n2. bond-radius sweep, bead-bonded, default mesh")
    for r in (1e-3, 2e-3, 3e-3, 4e-3, 5e-3):
        f, ndof, wall = solve(MagnetSpec(height=4e-3, top="bead-bonded", bond_radius=r))
        print(f"  bond radius {r * 1e3:3.0f} mm  {ndof:7d} DOF  {wall:6.1f} s  f_flex1 = {f:10.1f} Hz", flush=True)

    if not args.skip_search:
        print("\n3. convention search: D for 22.7 kHz (4 mm magnet, D 4-20 mm), then H_tall for 3.4 kHz")
        for v in VARIANTS:
            r = paper_convention(v)
            D = "none" if r.D is None else f"{r.D * 1e3:.3f} mm"
            H = "-" if r.H_tall is None else f"{r.H_tall * 1e3:.2f} mm"
            print(f"  {v:<12} D = {D:<10} H_tall = {H:<9} ({r.solves} D-search solves, {r.wall_s:.1f} s): "
                  f"{r.note}", flush=True)
    print(f"\ntotal {time.perf_counter() - t_all:.0f} s")


if __name__ == "__main__":
    main()
