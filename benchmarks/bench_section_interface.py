"""The magnet solve by harmonics (fem/section_interface.py) against the 3D model: error against run time.

For a few magnets of the joint test's grid, the face compliance (lateral C_xx, axial C_yy at f = 0;
the lateral C_xx(f) at half the first flexural frequency, where the chain's edge sits on a slender
magnet) and f1, each against the section at order 8 (the reference: p-convergence is geometric on the
graded section), by:

* the section at orders 2-6 (``section_interface``, the study's default order 4);
* the 3D model (``solve_magnet``) on its default mesh and on the joint grid's (1.5x coarser).

Each solve runs in this process, one BLAS thread, timed with its assembly (the 3D mesh is meshed anew:
the cache is a fresh folder). Prints DOF (the section's: harmonic 1's free unknowns; the 3D model's free
unknowns), wall time and the relative errors.

    python benchmarks/bench_section_interface.py [--magnets tall,short,glue,thin] [--orders 2,3,4,5,6]
"""

import argparse
import os
import tempfile
import time

MAGNETS = {  # (D, H) [mm], support: the joint grid's extremes and the paper's magnets
    "tall": (10.0, 42.94, "clamped"),
    "slender": (4.0, 64.0, "clamped"),
    "short": (10.0, 4.0, "clamped"),
    "glue": (8.0, 24.0, "glue"),
}
CUTOFF_HZ = 37.5e3  # the paper scene's: 2.5 x 15 kHz


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--magnets", default=",".join(MAGNETS))
    ap.add_argument("--orders", default="2,3,4,5,6")
    args = ap.parse_args()
    os.environ.setdefault("FEMGRAN_CACHE_DIR", tempfile.mkdtemp(prefix="femgran-bench-si-"))
    import numpy as np

    from femgran._parallel import one_blas_thread
    from femgran.fem.compliance import InterfaceCompliance
    from femgran.fem.geometry import default_mesh_size
    from femgran.fem.magnet import MagnetSpec
    from femgran.fem.section_interface import section_interface
    from femgran.fem.solution import solve_magnet

    names = ("f1", "C_lat", "C_ax", "C_lat(f1/2)")
    print(f"{'magnet':<8} {'method':<22} {'DOF':>7} {'wall s':>7}  " + "  ".join(f"{n:>12}" for n in names))
    for key in args.magnets.split(","):
        D, H, support = MAGNETS[key]
        spec = MagnetSpec(diameter=D * 1e-3, height=H * 1e-3, support=support)
        with one_blas_thread():
            solve_magnet(spec, CUTOFF_HZ, method="axisymmetric")  # the imports, untimed
            t = time.perf_counter()
            si = section_interface(spec, CUTOFF_HZ, order=8)
            t_ref = time.perf_counter() - t
            truth = {"f1": si.f_flex1_Hz, "C_lat": si.static[0, 0], "C_ax": si.static[1, 1]}
            ic = InterfaceCompliance("face", si.static, si.static2, si.omega, si.gains, None, np.zeros((4, 4)))
            truth["C_lat(f1/2)"] = ic.dynamic(0.5 * si.f_flex1_Hz)[0][0, 0].real
            print(f"{key:<8} {'section p8 (reference)':<22} {si.ndof:>7} {t_ref:>7.2f}")
            rows = []
            for p in (int(q) for q in args.orders.split(",")):
                t = time.perf_counter()
                s = section_interface(spec, CUTOFF_HZ, order=p)
                wall = time.perf_counter() - t
                icp = InterfaceCompliance("face", s.static, s.static2, s.omega, s.gains, None, np.zeros((4, 4)))
                got = {"f1": s.f_flex1_Hz, "C_lat": s.static[0, 0], "C_ax": s.static[1, 1],
                       "C_lat(f1/2)": icp.dynamic(0.5 * truth["f1"])[0][0, 0].real}
                rows.append((f"section p{p}", s.ndof, wall, got))
            for label, factor in (("3D default mesh", 1.0), ("3D joint grid (1.5x)", 1.5)):
                h = factor * default_mesh_size(spec.diameter, spec.height, False)
                s3 = MagnetSpec(diameter=spec.diameter, height=spec.height, support=support, mesh_size=h)
                t = time.perf_counter()
                sol = solve_magnet(s3, CUTOFF_HZ)
                wall = time.perf_counter() - t
                C = sol.compliance.static
                got = {"f1": sol.f_flex1_Hz, "C_lat": C[0, 0], "C_ax": C[1, 1],
                       "C_lat(f1/2)": sol.compliance.dynamic(0.5 * truth["f1"])[0][0, 0].real}
                rows.append((label, sol.ndof, wall, got))
        for label, ndof, wall, got in rows:
            errs = "  ".join(f"{abs(got[n] / truth[n] - 1):>12.1e}" for n in names)
            print(f"{key:<8} {label:<22} {ndof:>7} {wall:>7.2f}  {errs}", flush=True)
    print("errors relative to the section at order 8; wall: one BLAS thread, this process", flush=True)


if __name__ == "__main__":
    main()
