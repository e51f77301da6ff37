"""Throughput of the rigid-substrate Bloch solver (full 6-DOF bead cell).

Prints k-points per second for 1e5 k-points: the full solve (frequencies,
eigenvectors, polarisation, group velocities), the frequency-only path, and a
plain Python loop over numpy.linalg.eigh on M^-1/2 K(k) M^-1/2 (timed on a
subset and scaled), with the largest frequency difference between them.

    python benchmarks/bench_lattice.py [--nk 100000] [--repeat 3]
"""

import argparse
import math
import time

import numpy as np

from femgran.lattice.contact import paper_setup
from femgran.lattice import bead_chain_cell, solve_bands, solve_frequencies


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--nk", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    setup = paper_setup(Kt_S=2.36e6)
    cell = bead_chain_cell(setup)
    k = np.linspace(0.0, math.pi / setup.lattice_constant, args.nk)

    t_full, bands = best_of(lambda: solve_bands(cell, k, connect=False), args.repeat)
    t_freq, freqs = best_of(lambda: solve_frequencies(cell, k), args.repeat)

    w = 1.0 / np.sqrt(cell.mass)
    n_loop = min(args.nk, 20_000)
    idx = np.linspace(0, args.nk - 1, n_loop).astype(int)

    def loop():
        out = np.empty((n_loop, 6))
        for j, i in enumerate(idx):
            A = w[:, None] * cell.stiffness([k[i]])[0] * w[None, :]
            out[j] = np.linalg.eigh(A)[0]
        return np.sqrt(np.clip(out, 0, None)) / (2 * math.pi)

    t_loop_part, f_loop = best_of(loop, 1)
    t_loop = t_loop_part * args.nk / n_loop
    err = np.abs(bands.sorted_frequencies()[idx] - f_loop).max()
    print(f"k-points: {args.nk}, cell: 6 DOF (sagittal + horizontal 3x3 blocks), best of {args.repeat}")
    print(f"full solve (f, vectors, v_g):   {t_full:8.4f} s  {args.nk / t_full:12.0f} k/s")
    print(f"frequencies only:               {t_freq:8.4f} s  {args.nk / t_freq:12.0f} k/s")
    print(f"Python loop over numpy eigh:    {t_loop:8.4f} s  {args.nk / t_loop:12.0f} k/s "
          f"(timed on {n_loop}, scaled)")
    print(f"speed-up vs loop: full x{t_loop / t_full:.1f}, frequencies x{t_loop / t_freq:.1f}")
    print(f"max |f - f_loop| = {err:.3e} Hz (max f {f_loop.max():.0f} Hz)")


if __name__ == "__main__":
    main()
