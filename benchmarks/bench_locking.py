"""Locking: error against run time of displacement P2 and P2-P0 as nu -> 1/2, and the P2-P0 assembly cost.

Clamped D10 x H20 cylinder (E 160 GPa, rho 7600), first flexural frequency,
meshes h = 3, 2 (default), 1.4, 1.0 mm with the default edge grading (h / 8).
The reference per nu is the Richardson extrapolation of P2-P0 at h = 1.4, 1.0,
0.8 mm, cross-checked against displacement P2 extrapolated from the same meshes
(the two converge from opposite sides). Time = assembly + eigen-solve.

    python benchmarks/bench_locking.py [--quick]
"""

import argparse
import os
import statistics
import tempfile
import time

import numpy as np

from femgran.fem.convergence import richardson
from femgran.fem.elasticity import NU_LOCK, assemble_elasticity
from femgran.fem.magnet import MagnetSpec
from femgran.fem.meshing import mesh_cylinder
from femgran.fem.modes import solve_modes
from femgran.materials import Material

D, H = 10e-3, 20e-3
FORMS = ("displacement", "P2-P0")


def mesh_for(h):
    return mesh_cylinder(MagnetSpec(diameter=D, height=H, mesh_size=h).cylinder())


def solve(mesh, nu, form):
    t0 = time.perf_counter()
    model = assemble_elasticity(mesh, Material(E=160e9, nu=nu, rho=7600.0), formulation=form)
    f = solve_modes(model, 4).first_flexural_Hz()
    return f, time.perf_counter() - t0, model.ndof


def ladder(nus, table_h, ref_h):
    """f, time and DOFs per (nu, form, h)."""
    out = {}
    for h in sorted(set(table_h) | set(ref_h), reverse=True):
        mesh = mesh_for(h)
        for nu in nus:
            for form in FORMS:
                out[nu, form, h] = solve(mesh, nu, form)
    return out


def print_table(nus, table_h, ref_h, res):
    print(f"reference: Richardson of P2-P0 at h = {', '.join(f'{h * 1e3:g}' for h in ref_h)} mm; "
          f"nu_lock = {NU_LOCK} (auto uses P2-P0 above it)")
    for nu in nus:
        f0, p = richardson(np.array(ref_h), np.array([res[nu, "P2-P0", h][0] for h in ref_h]))
        fd0, pd = richardson(np.array(ref_h), np.array([res[nu, "displacement", h][0] for h in ref_h]))
        print(f"\nnu = {nu}: f_ref = {f0:.2f} Hz (P2-P0 order {p:.2f}); displacement extrapolated "
              f"{fd0:.2f} Hz (order {pd:.2f}), {fd0 / f0 - 1:+.1e}")
        print(f"  {'h mm':>5} {'DOFs':>7} | {'disp err':>9} {'time s':>7} | {'P2-P0 err':>9} {'time s':>7}")
        for h in table_h:
            (fd, td, n), (fp, tp, _) = res[nu, "displacement", h], res[nu, "P2-P0", h]
            print(f"  {h * 1e3:5.2f} {n:7d} | {fd / f0 - 1:+9.2e} {td:7.2f} | {fp / f0 - 1:+9.2e} {tp:7.2f}")
        for form in FORMS:
            errs = [abs(res[nu, form, h][0] / f0 - 1) for h in table_h]
            slope = np.polyfit(np.log(table_h), np.log(errs), 1)[0]
            print(f"  {form}: log-log slope of |err| over the table meshes {slope:.2f}")


def assembly_cost(hs, repeats=3):
    print("\nassembly time (median of %d), nu = 0.499, same mesh:" % repeats)
    print(f"  {'h mm':>5} {'DOFs':>7} {'displacement s':>15} {'P2-P0 s':>8} {'extra':>7} {'projection s':>13}")
    mat = Material(E=160e9, nu=0.499, rho=7600.0)
    for h in hs:
        mesh = mesh_for(h)
        t = {}
        for form in FORMS:
            runs = [assemble_elasticity(mesh, mat, formulation=form) for _ in range(repeats)]
            t[form] = statistics.median(m.timings_s["assemble"] for m in runs)
        proj = statistics.median(m.timings_s["projection"] for m in runs)  # runs: the P2-P0 ones (last)
        print(f"  {h * 1e3:5.2f} {runs[0].K.shape[0]:7d} {t['displacement']:15.3f} {t['P2-P0']:8.3f} "
              f"{t['P2-P0'] / t['displacement'] - 1:+7.1%} {proj:13.3f}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="coarser ladder (reference from 2, 1.4, 1.0 mm)")
    args = ap.parse_args()
    os.environ.setdefault("FEMGRAN_CACHE_DIR", tempfile.mkdtemp(prefix="bench_locking_"))
    nus = (0.3, 0.45, 0.49, 0.499)
    table_h = (3e-3, 2e-3, 1.4e-3, 1.0e-3)
    ref_h = (2e-3, 1.4e-3, 1.0e-3) if args.quick else (1.4e-3, 1.0e-3, 0.8e-3)
    t0 = time.perf_counter()
    res = ladder(nus, table_h, ref_h)
    print_table(nus, table_h, ref_h, res)
    assembly_cost((2e-3, 1.0e-3))
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
