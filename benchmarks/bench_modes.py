"""Error against run time of the magnet eigen-solve (default tall magnet, first ten modes).

For each mesh setting: wall time of mesh + assembly + factorisation + Lanczos
(meshes built fresh, no cache), DOFs, and f1's relative error against the
finest level. Then the factorisation backends compared on one setting.

    python benchmarks/bench_modes.py [--quick]
"""

import argparse
import time
from dataclasses import replace

import numpy as np

from femgran.fem.elasticity import assemble_elasticity
from femgran.fem.meshing import build_cylinder_mesh
from femgran.fem.magnet import tall_magnet
from femgran.fem.modes import solve_modes
from femgran.fem.solvers import available_backends


def run(spec, backend="auto", n=10):
    t0 = time.perf_counter()
    mesh = build_cylinder_mesh(spec.cylinder())
    t1 = time.perf_counter()
    model = assemble_elasticity(mesh, spec.materials(), element_order=spec.element_order)
    t2 = time.perf_counter()
    modes = solve_modes(model, n, backend=backend)
    t3 = time.perf_counter()
    f1 = modes.frequencies[modes.first("flexural")]
    return {"ndof": model.ndof, "mesh": t1 - t0, "assemble": t2 - t1, "factorize": modes.timings_s["factorize"],
            "lanczos": modes.timings_s["lanczos"], "classify": (t3 - t2) - sum(modes.timings_s.values()),
            "total": t3 - t0, "f1": f1, "backend": modes.backend}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the finest reference level")
    args = ap.parse_args()
    base = tall_magnet()
    settings = [
        ("P2 h=4.0 no grading", replace(base, mesh_size=4e-3, edge_size=0)),
        ("P2 h=2.5 no grading", replace(base, mesh_size=2.5e-3, edge_size=0)),
        ("P2 default", base),
        ("P2 h=2.0 edge 0.1", replace(base, mesh_size=2e-3, edge_size=0.1e-3)),
        ("P2 fine", replace(base, resolution="fine")),
        ("P2 h=1.2 edge 0.06", replace(base, mesh_size=1.2e-3, edge_size=0.06e-3)),
        ("P1 h=1.5", replace(base, mesh_size=1.5e-3, element_order=1, edge_size=0)),
    ]
    ref_spec = replace(base, mesh_size=1.0e-3, edge_size=0.04e-3)
    rows = [(name, run(s)) for name, s in settings]
    if args.quick:
        ref = rows[-2][1]["f1"]
        ref_name = rows[-2][0]
    else:
        r = run(ref_spec)
        rows.append(("P2 h=1.0 edge 0.04 (reference)", r))
        ref, ref_name = r["f1"], "P2 h=1.0 edge 0.04"
    print(f"default tall magnet D = {base.diameter * 1e3:g} mm, H = {base.height * 1e3:g} mm, clamped; "
          f"first 10 modes; f1 error against {ref_name} (f1 = {ref:.3f} Hz)")
    head = f"{'setting':<32}{'ndof':>8}{'mesh':>7}{'asm':>7}{'fact':>7}{'lanc':>7}{'class':>7}{'total':>8}{'f1 Hz':>12}{'err':>10}"
    print(head)
    for name, r in rows:
        err = abs(r["f1"] / ref - 1)
        print(f"{name:<32}{r['ndof']:>8}{r['mesh']:7.2f}{r['assemble']:7.2f}{r['factorize']:7.2f}"
              f"{r['lanczos']:7.2f}{r['classify']:7.2f}{r['total']:8.2f}{r['f1']:12.3f}{err:10.1e}")
    print()
    print("factorisation backends, P2 h=2.0 edge 0.1:")
    spec = replace(base, mesh_size=2e-3, edge_size=0.1e-3)
    for b in available_backends():
        r = run(spec, backend=b)
        print(f"  {b:<8} factorize {r['factorize']:6.2f} s  lanczos {r['lanczos']:6.2f} s  total {r['total']:6.2f} s")


if __name__ == "__main__":
    main()
