"""Accuracy and speed of the array magnetostatics (femgran.fem.magnetostatics.array, issue 20).

1. N = 1 against the axisymmetric model (an independent P2 discretisation, error ~1e-5): error of
   the single-level force and of the two-level Richardson value against run time.
2. The periodic cell and N = 5 (tall magnet D = 10 mm, H = 42.94 mm, saturating 440C, touching on
   Hertz flats): F, F0 over mesh levels, their Richardson values (levels h and 1.5 h), error against
   the finest pair's extrapolation, and wall time. Target: N = 5 to 1 % (F) / 3 % (F0) in <= 60 s.
3. The contact separation of the flats and the air box: F and F0 must stop moving.
4. The mesh rule's parts, one at a time (periodic cell): which refinement buys accuracy.
5. gmsh's 3D mesher (HXT at its default optimiser threshold and at femgran's, Delaunay) at levels 2.5
   and 2.0 (the joint test's): F and F0 (Richardson values, the ``array_force`` result) against the
   default mesher at level 0.8, with their error estimates, and wall time with its meshing share.

    python benchmarks/bench_array_force.py [1 2 3 4 5]
"""

import sys
import time
from dataclasses import replace

from femgran.fem.magnetostatics import BH_CURVES, bead_force
from femgran.fem.magnetostatics import array_mesh as am
from femgran.fem.magnetostatics.array import COARSE, _ArrayGeometry, _flats, _middle, _middle_contact, _solve_once

D, H, d = 10e-3, 42.94e-3, 15.875e-3
STEEL = BH_CURVES["steel-440C"]
Q = COARSE**2 - 1


def _geo(n, gap=0.0, level=1.0, **kw):
    fm, fb = _flats(30.0, 7.5, d / 2) if gap == 0 else (0.0, 0.0)  # Hertz radii near the forces found
    return _ArrayGeometry(n_beads=n, Rm=D / 2, H=H, Rb=d / 2, gap=gap, flat_m=fm, flat_b=fb, sep=kw.get("sep", 5e-6),
                          box=kw.get("box", 3.0), level=level)


def _timed(g, pol="alternating", bead=STEEL):
    t = time.perf_counter()
    s = _solve_once(g, pol, 1.37, 1.05, bead)
    return s, time.perf_counter() - t


def one_bead():
    print("1. N = 1 vs the axisymmetric model (gap 50 um)")
    for label, bead, kw in (("mu_r = 100", 100.0, {"bead_mu_r": 100.0}), ("440C", STEEL, {})):
        ref = bead_force(D, H, gap=50e-6, **kw).F_N
        print(f"   {label}: axisymmetric F = {ref:.4f} N")
        print(f"   {'level':>6} {'ndof':>7} {'wall_s':>7} {'F_N':>9} {'err':>8} {'Richardson':>10} {'err':>8}")
        prev = None
        for level in (1.5, 1.0, 0.7, 0.5):
            s, t = _timed(_geo(1, 50e-6, level), bead=bead)
            F = s.F[0]
            q = None if prev is None else (prev[0] / level) ** 2 - 1  # Richardson, order 2, this pair's ratio
            rich = "" if q is None else f"{F + (F - prev[1]) / q:10.4f} {(F + (F - prev[1]) / q) / ref - 1:+8.1e}"
            print(f"   {level:6.2f} {s.ndof:7d} {t:7.1f} {F:9.4f} {F / ref - 1:+8.1e} {rich}")
            prev = (level, F)


def chains():
    print("\n2. F (middle bead) and F0 (middle contact), D = 10 mm, H = 42.94 mm, 440C, touching")
    for n in (0, 5):
        for pol in ("alternating", "equal"):
            print(f"   {'periodic' if n == 0 else f'N = {n}'}, {pol}")
            print(f"   {'level':>6} {'ndof':>7} {'wall_s':>7} {'F_N':>8} {'F0_N':>8}   Richardson (h, 1.5h): F, F0")
            c = None  # the previous level: sizes x 1.5
            for level in (2.25, 1.5, 1.0, 1 / 1.5):
                if n == 5 and level < 0.9:
                    continue  # ~250k unknowns: beyond a quick benchmark on 2 shared cores
                s, t = _timed(_geo(n, 0.0, level), pol)
                F, F0 = _middle(s.F), (_middle_contact(s.F0) if len(s.F0) else float("nan"))
                rich = "" if c is None else f"   {F + (F - c[0]) / Q:8.3f} {F0 + (F0 - c[1]) / Q:8.3f}"
                c = (F, F0)
                print(f"   {level:6.3f} {s.ndof:7d} {t:7.1f} {F:8.3f} {F0:8.3f}{rich}")


def contact_and_box():
    print("\n3. Contact separation and air box (periodic alternating, N = 5 alternating; level 1.5)")
    for n in (0, 5):
        for label, g in (("sep 5 um", _geo(n, 0.0, 1.5)), ("sep 2.5 um", _geo(n, 0.0, 1.5, sep=2.5e-6)),
                         ("no flats", replace(_geo(n, 0.0, 1.5), flat_m=0.0, flat_b=0.0)),
                         ("box 6", _geo(n, 0.0, 1.5, box=6.0))):
            s, t = _timed(g)
            F0 = _middle_contact(s.F0) if len(s.F0) else float("nan")
            print(f"   {'periodic' if n == 0 else 'N = 5':>8} {label:<11} F = {_middle(s.F):8.3f}  F0 = {F0:8.3f}  "
                  f"({s.ndof} unknowns, {t:.1f} s)")


def mesh_parts():
    print("\n4. One part of the mesh rule refined (sizes x 0.5) at a time: periodic alternating, level 1")
    base = dict(am._FACTORS)
    for part in [None] + list(base):
        am._FACTORS.update(base)
        if part:
            am._FACTORS[part] = 0.5 * base[part]
        s, t = _timed(_geo(0, 0.0, 1.0))
        print(f"   {part or 'the rule':<8} F = {s.F[0]:8.3f} N  {s.ndof:7d} unknowns  {t:6.1f} s")
    am._FACTORS.update(base)


def mesh_algorithm():
    from femgran.fem.magnetostatics import array_force

    print("\n5. gmsh's 3D mesher: N = 5 on D x H magnets, 440C, touching; F and F0 (the array_force result) against "
          "the default mesher at level 0.8 (its Richardson value with level 1.2)")
    base = (am._ALGORITHM_3D, am._OPTIMIZE_THRESHOLD)
    variants = (("HXT, optimiser threshold 0.3 (gmsh's default)", 10, 0.3), ("HXT, threshold 0.1 (femgran's)", 10, 0.1),
                ("Delaunay, threshold 0.3", 1, 0.3))
    for Dm, Hm, pol in ((6e-3, 16e-3, "alternating"), (10e-3, 45e-3, "alternating")):
        am._ALGORITHM_3D, am._OPTIMIZE_THRESHOLD = base
        ref = array_force(Dm, Hm, polarity=pol, level=0.8)
        print(f"   D {Dm * 1e3:g} x H {Hm * 1e3:g} mm, {pol}: reference F = {ref.F_N:.3f} N, F0 = {ref.F0_N:.3f} N "
              f"({ref.timings_s['total']:.0f} s)")
        print(f"   {'mesher':<46} {'level':>5} {'ndof':>6} {'wall_s':>6} {'mesh_s':>6} {'F err':>8} {'est':>6} "
              f"{'F0 err':>8} {'est':>6}")
        for name, alg, thr in variants:
            am._ALGORITHM_3D, am._OPTIMIZE_THRESHOLD = alg, thr
            for level in (2.5, 2.0):
                r = array_force(Dm, Hm, polarity=pol, level=level)
                print(f"   {name:<46} {level:5.1f} {r.ndof:6d} {r.timings_s['total']:6.1f} {r.timings_s['mesh']:6.1f} "
                      f"{r.F_N / ref.F_N - 1:+8.1e} {r.F_error_estimate_rel:6.3f} {r.F0_N / ref.F0_N - 1:+8.1e} "
                      f"{r.F0_error_estimate_rel:6.3f}", flush=True)
    am._ALGORITHM_3D, am._OPTIMIZE_THRESHOLD = base


if __name__ == "__main__":
    parts = sys.argv[1:] or ["1", "2", "3", "4", "5"]
    for k, f in (("1", one_bead), ("2", chains), ("3", contact_and_box), ("4", mesh_parts), ("5", mesh_algorithm)):
        if k in parts:
            f()
