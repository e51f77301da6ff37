"""Speed and accuracy of the coupled chain (tall magnet, Hertzian contact).

1. Route 1 (bead + reduced magnet cell) for 200 k-points after the reduction.
2. Route 2 (k(omega), companion linearisation) for 2000 frequencies.
3. A 15-bead spectrum with 3000 frequencies (rigid magnet).
4. Route 1's error against the number of retained modes (and run time): the lowest
   sagittal frequency at k = 0.3 pi/a against route 2 with the magnet's full
   dynamic compliance (second-order mode acceleration, 60 modes).

    python benchmarks/bench_coupled.py
"""

import math
import time

import numpy as np
from scipy import optimize

from femgran.lattice.chain import finite_chain_spectrum
from femgran.lattice.contact import paper_setup
from femgran.coupling.cells import coupled_cell
from femgran.fem.reduction import reduce_magnet
from femgran.fem.compliance import interface_compliance
from femgran.fem.magnet import build_magnet, tall_magnet
from femgran.fem.modes import solve_modes
from femgran.lattice import SubstrateStiffness, complex_bands, solve_bands
from femgran.coupling.substrate import series_stiffness


def main():
    s = paper_setup()
    a = s.lattice_constant
    model, _ = build_magnet(tall_magnet())
    t = time.perf_counter()
    modes = solve_modes(model, 60)
    ic = interface_compliance(model, solve_modes(model, 60, classify=False))
    t_fem = time.perf_counter() - t
    red = reduce_magnet(ic, modes, f_cutoff_Hz=30e3)
    cell = coupled_cell(s, red)
    k = np.linspace(0, math.pi / a, 200)
    t = time.perf_counter()
    solve_bands(cell, k)
    t1 = time.perf_counter() - t
    print(f"magnet: {model.ndof} DOF, 60 modes + compliance in {t_fem:.1f} s; reduced to {red.n_modes} modes")
    print(f"route 1, 200 k-points (cell of {cell.ndof} DOF): {t1 * 1e3:.1f} ms")
    f = np.linspace(100, 15000, 2000)
    t = time.perf_counter()
    complex_bands(s, f)
    print(f"route 2, 2000 frequencies (rigid magnet): {time.perf_counter() - t:.2f} s")
    t = time.perf_counter()
    finite_chain_spectrum(s, 15, np.linspace(100, 15000, 3000))
    print(f"15-bead spectrum, 3000 frequencies: {time.perf_counter() - t:.2f} s")

    def full(fr):
        C = ic.dynamic([fr])[0]
        return SubstrateStiffness.diagonal(series_stiffness(s.Kt_S, C[0, 0]), series_stiffness(s.Kt_N, C[1, 1]),
                                           series_stiffness(s.Kt_S, C[2, 2]), series_stiffness(s.Kt_T, C[3, 3]))

    kq = 0.3 * math.pi / a

    def mismatch(fr):  # distance of route 2's nearest real root from kq, signed by a scan
        roots = complex_bands(s, [fr], substrate=full).k[0]
        real = roots[np.abs(roots.imag) * a < 1e-9].real
        return real

    print("route 1 lowest sagittal f at k = 0.3 pi/a against the number of retained modes:")
    ref = None
    rows = []
    t = time.perf_counter()
    ic0 = interface_compliance(model)  # static compliance: one factorisation, needed at any m
    t_static = time.perf_counter() - t
    for m in (0, 2, 4, 6, 10, 16, 24):
        # run time of the whole route for m modes: eigen solve of m modes + reduction + Bloch solve
        t = time.perf_counter()
        mm = solve_modes(model, m) if m else modes
        red_m = reduce_magnet(ic0, mm, n_modes=m)
        b = solve_bands(coupled_cell(s, red_m), [kq]).in_plane("sagittal")
        dt = time.perf_counter() - t + t_static
        rows.append((m, red_m.n_modes, float(b.frequencies[0, 0]), dt))
    # reference: route 2 with the full dynamic compliance, root-found in f near the route-1 value
    f_guess = rows[-1][2]

    def g(fr):
        r = mismatch(fr)
        return (r[np.argmin(np.abs(r - kq))] - kq) if r.size else 1.0

    ref = optimize.brentq(g, 0.98 * f_guess, 1.02 * f_guess, xtol=1e-9)
    for m, n, fr, dt in rows:
        print(f"  {n:3d} modes: f = {fr:10.3f} Hz, |f - f_route2|/f = {abs(fr / ref - 1):.1e}, "
              f"run time (static compliance + modes + reduction + Bloch) {dt:.2f} s")
    print(f"  route 2 with the full compliance: {ref:.3f} Hz")


if __name__ == "__main__":
    main()
