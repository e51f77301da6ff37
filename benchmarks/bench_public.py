"""Public benchmarks of the mesh path: error against DOF and wall time (docs/validation.md, "Benchmarks").

Three problems, each meshed here with gmsh (benchmarks/public_meshes.py, files in a temporary
folder, never committed) and solved through the user's path, ``femgran modes --mesh ... --json``
(in-process: read_mesh -> assemble_elasticity(fix=...) -> solve_modes(classify="auto")):

1. the thick square plate 10 x 10 x 1 m with the hard simple support (u_z and the tangential
   in-plane component fixed on each side face), first nine modes against the exact 3D solution
   (antisymmetric Rayleigh-Lamb roots at kappa = pi sqrt(p^2 + q^2) / a, and omega = c_T kappa);
2. the free sphere (R = 1 m, steel), first five elastic multiplets against Lamb's equations;
3. the free thin plate NAFEMS FV12 (10 x 10 x 0.05 m), six elastic modes against NAFEMS' values and the
   converged Kirchhoff values (free_plate_kirchhoff_frequencies; NAFEMS's 4.233 / 7.416 Hz are 1 % above them).

    python benchmarks/bench_public.py [--quick] [--only plate|sphere|fv12]

Wall time is the whole command (mesh read, assembly, shift, factorisation, Lanczos).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# one MKL thread: on a shared, loaded machine PARDISO's threaded solves were 5x slower (54 ms
# against 10.7 ms per solve at 17k DOF, load average 5 on 2 cores)
os.environ.setdefault("MKL_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))
import public_meshes as pm  # noqa: E402

from femgran.cli import main  # noqa: E402
from femgran.fem.analytic import (NAFEMS_FV12_HZ, free_plate_kirchhoff_frequencies,  # noqa: E402
                                  simply_supported_plate_frequencies, sphere_frequencies)
from femgran.materials import Material  # noqa: E402

STEEL = Material(E=200e9, nu=0.3, rho=8000.0, name="steel")
MAT = ["--E-GPa", "200", "--nu", "0.3", "--rho-kg-m3", "8000"]


def modes_json(argv: list[str]) -> tuple[dict, float]:
    """``femgran modes ... --json`` in-process: its result and wall time."""
    buf = io.StringIO()
    t = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        code = main(["modes", *argv, "--json"])
    wall = time.perf_counter() - t
    if code != 0:
        raise RuntimeError(f"femgran modes {' '.join(argv)} exited {code}")
    return json.loads(buf.getvalue()), wall


def thick_plate(levels, folder: Path) -> list[dict]:
    exact = simply_supported_plate_frequencies(10.0, 1.0, STEEL, n=9)
    f_ex = np.array([r[0] for r in exact])
    print("\nthick plate 10 x 10 x 1 m, hard simple support; exact (Hz): "
          + ", ".join(f"{f:.4f} {k[0]}{pq}" for f, k, pq in exact))
    print(f"{'h_m':>5} {'layers':>6} {'ndof':>7} {'wall_s':>7} {'max_err':>9}  errors of modes 1-9")
    rows = []
    for h, layers in levels:
        path = pm.plate(folder / f"plate_{h}_{layers}.msh", 10, 10, 1, h, layers=layers)
        fixes = sum([["--fix", f] for f in pm.SIMPLE_SUPPORT], [])
        r, wall = modes_json(["--mesh", str(path), *fixes, *MAT, "--n", "9"])
        f = np.array([m["f_Hz"] for m in r["modes"]])
        err = np.abs(f / f_ex - 1)
        kinds = [m["kind"] for m in r["modes"]]
        rows.append(dict(h=h, layers=layers, ndof=r["ndof"], wall=wall, err=err, kinds=kinds,
                         res=max(m["residual"] for m in r["modes"])))
        print(f"{h:5.2f} {layers:6d} {r['ndof']:7d} {wall:7.1f} {err.max():9.1e}  "
              + " ".join(f"{e:.1e}" for e in err))
    print("labels at the finest level:", rows[-1]["kinds"])
    return rows


def free_sphere(levels, folder: Path) -> list[dict]:
    exact = sphere_frequencies(1.0, STEEL, 2000.0)[:5]
    print("\nfree sphere R = 1 m; exact multiplets (Hz): "
          + ", ".join(f"{k[0].upper()}{n} {f:.3f} (x{m})" for f, k, n, m in exact))
    nmodes = 6 + sum(r[3] for r in exact)
    print(f"{'h_m':>5} {'ndof':>7} {'wall_s':>7} {'rigid':>5} {'max_err':>9}  per multiplet: max |f/f_exact - 1|")
    rows = []
    for h in levels:
        path = pm.sphere(folder / f"sphere_{h}.msh", 1.0, h)
        r, wall = modes_json(["--mesh", str(path), *MAT, "--n", str(nmodes)])
        f = np.array([m["f_Hz"] for m in r["modes"]])
        kinds = [m["kind"] for m in r["modes"]]
        nrig = sum(k == "rigid" for k in kinds)
        errs, labels_ok, i = [], True, 6
        for fe, kind, n, mult in exact:
            errs.append(np.abs(f[i:i + mult] / fe - 1).max())
            labels_ok &= all(k == kind for k in kinds[i:i + mult])
            i += mult
        rows.append(dict(h=h, ndof=r["ndof"], wall=wall, err=np.array(errs), rigid=nrig, labels=labels_ok,
                         res=max(m["residual"] for m in r["modes"])))
        print(f"{h:5.2f} {r['ndof']:7d} {wall:7.1f} {nrig:5d} {max(errs):9.1e}  "
              + " ".join(f"{e:.1e}" for e in errs) + ("" if labels_ok else "  (labels differ)"))
    return rows


def fv12(levels, folder: Path) -> list[dict]:
    ref = np.array(NAFEMS_FV12_HZ)
    kir = free_plate_kirchhoff_frequencies(10.0, 10.0, 0.05, STEEL, n=6)
    print("\nfree thin plate 10 x 10 x 0.05 m (NAFEMS FV12); NAFEMS (Hz): " + ", ".join(f"{f:g}" for f in ref)
          + "; converged Kirchhoff (Legendre Ritz): " + ", ".join(f"{f:.4f}" for f in kir))
    print(f"{'h_m':>5} {'layers':>6} {'ndof':>7} {'wall_s':>7} {'shift+fact+lanczos_s':>22} {'max_res':>8} "
          f"{'vs_kirch':>8}  signed errors of modes 7-12 vs Kirchhoff | vs NAFEMS")
    rows = []
    for h, layers in levels:
        path = pm.plate(folder / f"fv12_{h}_{layers}.msh", 10, 10, 0.05, h, layers=layers)
        r, wall = modes_json(["--mesh", str(path), *MAT, "--n", "12"])
        f = np.array([m["f_Hz"] for m in r["modes"]])
        kinds = [m["kind"] for m in r["modes"]]
        err = f[6:12] / ref - 1
        err_k = f[6:12] / kir - 1
        t = r["timings_s"]
        parts = f"{t['solve_shift']:.1f}+{t['solve_factorize']:.1f}+{t['solve_lanczos']:.1f}"
        rows.append(dict(h=h, layers=layers, ndof=r["ndof"], wall=wall, err=err, err_kirchhoff=err_k, parts=parts,
                         rigid=sum(k == "rigid" for k in kinds), res=max(m["residual"] for m in r["modes"])))
        print(f"{h:5.2f} {layers:6d} {r['ndof']:7d} {wall:7.1f} {parts:>22} {rows[-1]['res']:8.1e} "
              f"{np.abs(err_k).max():8.1e}  " + " ".join(f"{e:+.1e}" for e in err_k) + " | "
              + " ".join(f"{e:+.1e}" for e in err) + f"  rigid {rows[-1]['rigid']}")
    return rows


def main_(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the coarse levels only")
    ap.add_argument("--only", choices=("plate", "sphere", "fv12"), default=None)
    args = ap.parse_args(argv)
    plate_levels = [(1.0, 3), (0.7, 3), (0.7, 4)] + ([] if args.quick else [(0.65, 4), (0.6, 4), (0.6, 5), (0.5, 4)])
    sphere_levels = [0.5, 0.25] + ([] if args.quick else [0.2, 0.18, 0.17, 0.15])
    fv12_levels = [(1.0, 2), (0.7, 2), (0.5, 2), (0.5, 1)] + ([] if args.quick else [(0.35, 2), (0.35, 1), (0.3, 1),
                                                                      (0.3, 2), (0.25, 1)])
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if args.only in (None, "plate"):
            thick_plate(plate_levels, folder)
        if args.only in (None, "sphere"):
            free_sphere(sphere_levels, folder)
        if args.only in (None, "fv12"):
            fv12(fv12_levels, folder)


if __name__ == "__main__":
    main_()
