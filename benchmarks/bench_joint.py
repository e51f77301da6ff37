"""The joint test's interpolation: error against run time for coarse grids of 3, 5 and 9 points per axis.

The joint test computes every feature exactly on a coarse (D, H) grid and interpolates it linearly in
(log D, log H) onto a fine grid. Here, for the rough contact on rigid magnets (H2; its λ fitted to the
edge at every point), with a smooth force model that is not a power law (F saturating in H as the
field of a finite cylinder does), the interpolated λ, ZGV and short-magnet drop are compared with the
same features computed exactly at 7 x 7 points of each fine grid (every coarse grid point is also a fine
point, so the fine axes differ between grids), for each coarse grid; the joint test's
wall time is printed beside. Run: ``python benchmarks/bench_joint.py``.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from femgran.lattice.features import ExtractorSettings
from femgran.study.joint import ForceGrid, JointContext, ModelFactory, _zgv_near, fit_lambda_um, joint_test
from femgran.study.explanations import k0_edge_Hz
from femgran.study.scene import default_scene_path, load_scene

D_RANGE, H_RANGE = (6.0, 14.0), (8.0, 64.0)


def forces(D, H):
    """Saturating in H (about as a cylinder's field at its face), a power of D; F0 grows with both."""
    F = 31.0 * (D / 10) ** 1.6 * (1 - np.exp(-H / (0.45 * D))) / (1 - math.exp(-42.94 / 4.5))
    F0 = 7.5 * (D / 10) ** 2.2 * (1 - np.exp(-H / (0.8 * D))) / (1 - math.exp(-42.94 / 8.0))
    return F, F0


def grid(n):
    D = np.exp(np.linspace(*np.log(D_RANGE), n))
    H = np.exp(np.linspace(math.log(4.0), math.log(H_RANGE[1]), n + 1))  # the 4 mm magnets' height included
    H = np.unique(np.r_[4.0, H[H > 4.0 + 1e-9]])
    DD, HH = np.meshgrid(D, H, indexing="ij")
    F, F0 = forces(DD, HH)
    return ForceGrid(("alternating",), D, H, F[None], F0[None], np.full((1,) + F.shape, 1e-3),
                     np.full((1,) + F.shape, 1e-3))


def main():
    base = load_scene(default_scene_path())
    hs = base.hypotheses
    ctx = JointContext(base.study.f_range_Hz, base.chain.loss_factor,
                       ExtractorSettings(prominence_dB=hs.prominence_dB, depth_dB=hs.depth_dB), nk=base.study.nk)
    nf = 21
    sub = np.arange(0, nf, 3)  # 7 x 7 fine points checked exactly
    exact = {}
    print(f"{'grid':>6} {'wall (s)':>9} {'λ err max':>10} {'ZGV err max':>12} {'drop err max':>13}")
    for n in (3, 5, 9):
        H_tall = tuple(float(h) for h in np.exp(np.linspace(*np.log(H_RANGE), n)))
        js = replace(base.joint, diameters_mm=tuple(float(d) for d in np.exp(np.linspace(*np.log(D_RANGE), n))),
                     heights_mm=H_tall, polarities=("alternating",), drive_kinds=("force",), fine_points=nf)
        scene = replace(base, joint=js)
        t = time.perf_counter()
        res = joint_test(scene, grid(n), None)
        wall = time.perf_counter() - t
        f = res.region("H2").fields
        errs = {"lam": [], "zgv": [], "drop": []}
        for i in sub:
            for j in sub:
                D, H = float(res.D_mm[i]), float(res.H_mm[j])
                key = (round(D, 9), round(H, 9))  # the fine axes differ between grids: key by the point
                if key not in exact:
                    F, F0 = forces(D, H)
                    Fs, F0s = forces(D, 4.0)
                    fac = ModelFactory(scene, "rough", float(F), float(F0))
                    lam = fit_lambda_um(fac, 1870.0, "force", ctx)
                    short = ModelFactory(scene, "rough", float(Fs), float(F0s))
                    exact[key] = (lam, _zgv_near(fac.cell(lam), ctx, 4570.0),
                                     k0_edge_Hz(short.cell(lam)) / short.hertz_rigid_edge_Hz() - 1)
                lam, zgv, drop = exact[key]
                errs["lam"].append(abs(f["lam"][0, 0, 0, i, j] / lam - 1))
                if zgv is not None and np.isfinite(f["zgv"][0, 0, 0, i, j]):
                    errs["zgv"].append(abs(f["zgv"][0, 0, 0, i, j] / zgv - 1))
                errs["drop"].append(abs(f["drop"][0, 0, 0, i, j] - drop))
        print(f"{n:>3}x{n:<2} {wall:9.1f} {max(errs['lam']):10.2e} {max(errs['zgv'], default=float('nan')):12.2e} "
              f"{max(errs['drop']):13.2e}")


if __name__ == "__main__":
    main()
