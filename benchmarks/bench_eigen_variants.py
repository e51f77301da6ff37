"""The magnet eigen solve, variant by variant (issue 22): which way to the ten lowest modes is fastest.

On the tall magnet (D 10 x H 42 mm) and the 10 x 4 mm magnet, clamped, default resolution, K and M
are assembled once (femgran.fem.magnet.build_magnet) and each variant below computes the same 12
eigenpairs ``solve_modes(model, 10)`` computes (ten asked for, two more so that a degenerate pair is
not cut in half):

a. femgran's route: ``solve_modes`` end to end (a0, with its checks and the beam classification),
   before issue 22 and now, and its solve alone: a1 as it was before (the shift estimate of
   femgran.fem.shift, five block inverse-iteration steps on a factorised K + |sigma0| M, then ARPACK's
   shift-invert Lanczos, eigsh, on it with tol 0), a2-a4 with fewer steps or ARPACK tol 1e-10, a5 as
   it is now (the estimate stops after the step that decides, one on a clamped magnet; tol 1e-10);
b. eigsh shift-invert without the shift estimate: sigma0 = -1e-10 ||K||_1/||M||_1 (the shift the
   route ends at for a clamped body), the beam formula's shift (femgran.fem.shift.
   estimate_lowest_frequency) or sigma = 0 (K itself: definite for a clamped body), with ARPACK's
   basis size ncv and tolerance tol varied;
c. block methods on one factorisation of K - sigma0 M, every solve with a block of right-hand sides:
   subspace (block inverse) iteration with Rayleigh-Ritz on p vectors, and a block Krylov space
   (block shift-invert Lanczos, full M-reorthogonalisation, Rayleigh-Ritz over the whole space,
   restarted from the Ritz vectors when not converged);
d. scipy's LOBPCG, preconditioned by the same factorisation.

Per variant: wall time (median of --reps, the factorisation included), the solves it made (calls /
right-hand sides), the twelve eigenfrequencies' largest relative difference from a tight reference
(eigsh with ncv 80, tol 0) -- for the ten lowest and all twelve -- and from the route before issue 22 (a1), and
the largest normwise backward error (femgran.fem.eigencheck.backward_errors; the route refuses
above 1e-8). Before the variants, the parts they are built from: one factorisation, one solve with
1 and with 12 right-hand sides, and PARDISO's fill-reducing orderings (iparm(2): 0 minimum degree,
which femgran's iparm(1) = 1 with a zeroed iparm selects; 2 METIS nested dissection; 3 its OpenMP
version).

The load average is printed at the start and the end: the machine has 2 cores.

    python benchmarks/bench_eigen_variants.py [--reps 3] [--magnets tall short]
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import statistics
import time
import warnings
from contextlib import contextmanager

import numpy as np
import scipy.linalg as la
import scipy.sparse.linalg as sla

import femgran.fem.shift as shift_module
from femgran.fem.eigencheck import backward_errors, stiffness_scale
from femgran.fem.magnet import build_magnet, short_magnet, tall_magnet
from femgran.fem.modes import solve_modes
from femgran.fem.shift import SHIFT0_RTOL, estimate_lowest_frequency, estimate_shift
from femgran.fem.solvers import factorize

#: Eigenpairs every variant computes: what solve_modes(model, 10) asks ARPACK for (10 + 2).
K_PAIRS = 12
#: Modes compared (the ones solve_modes returns).
N_MODES = 10
MAGNETS = {"tall": ("tall D 10 x H 42 mm", tall_magnet), "short": ("D 10 x H 4 mm", short_magnet)}


def loadavg() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


class Counted:
    """A factorisation's solve, counting calls and right-hand sides."""

    def __init__(self, F):
        self.F = F
        self.calls = 0
        self.rhs = 0

    def solve(self, b):
        b = np.asarray(b)
        self.calls += 1
        self.rhs += 1 if b.ndim == 1 else b.shape[1]
        return self.F.solve(b)

    def operator(self):
        n = self.F.n
        return sla.LinearOperator((n, n), matvec=self.solve, matmat=self.solve, dtype=float)


@contextmanager
def shifted_factor(K, M, backend):
    """(sigma0, Counted factorisation of K - sigma0 M), freed on exit: the block variants' common start."""
    sigma = -SHIFT0_RTOL * stiffness_scale(K, M)
    F = factorize((K - sigma * M).tocsr(), backend)
    try:
        yield sigma, Counted(F)
    finally:
        F.free()


def _m_orthonormal(X, M):
    """X M-orthonormalised (eigen-decomposition of the Gram matrix; drops dependent directions)."""
    G = X.T @ (M @ X)
    G = 0.5 * (G + G.T)
    w, V = np.linalg.eigh(G)
    keep = w > 1e-13 * w.max()
    return X @ (V[:, keep] / np.sqrt(w[keep])[None, :])


def _ritz(X, K, M, k):
    """Rayleigh-Ritz on span X: the k lowest Ritz pairs (values ascending, vectors M-orthonormal)."""
    KX, MX = X.T @ (K @ X), X.T @ (M @ X)
    theta, Y = la.eigh(0.5 * (KX + KX.T), 0.5 * (MX + MX.T))
    return theta[:k], X @ Y[:, :k], theta, X @ Y


def _rel_residual(K, M, X, lam):
    """||K x - lam M x||_2 / (lam ||M x||_2) per pair."""
    MX = M @ X
    return np.linalg.norm(K @ X - MX * lam[None, :], axis=0) / (np.abs(lam) * np.linalg.norm(MX, axis=0))


# ----------------------------------------------------------------------------- the variants
# each: (K, M, model, backend) -> (lam, X, counter, note)

@contextmanager
def old_estimate(on: bool = True):
    """estimate_shift as it was before issue 22: always all its steps (no early stop once decided)."""
    saved = shift_module.DECIDED_RTOL
    if on:
        shift_module.DECIDED_RTOL = math.inf
    try:
        yield
    finally:
        shift_module.DECIDED_RTOL = saved


class _CountedFactorization:
    """A Factorization whose solves are counted (the shift estimate's included)."""

    def __init__(self, F, counter):
        self._F, self._c = F, counter
        self.backend, self.n = F.backend, F.n

    def solve(self, b):
        return self._c.solve(b)

    def free(self):
        self._F.free()


def v_femgran_route(steps=5, tol=0.0, early_stop=False, ncv=None):
    """a: estimate_shift (``steps`` block inverse-iteration steps; with ``early_stop`` it stops once
    decided, as femgran does since issue 22), then eigsh on its factorisation (or a new one at the
    shift)."""
    def run(K, M, model, backend):
        counters = []

        def counted_factorize(A, backend="auto", indefinite=False):
            F = factorize(A, backend, indefinite)
            counters.append(Counted(F))
            return _CountedFactorization(F, counters[-1])

        real = shift_module.factorize
        shift_module.factorize = counted_factorize
        try:
            with old_estimate(not early_stop):
                sigma, F, info = estimate_shift(K, M, backend=backend, steps=steps)
        finally:
            shift_module.factorize = real
        if F is None:
            F = counted_factorize((K - sigma * M).tocsr(), backend)
        c = counters[-1]
        try:
            lam, X = sla.eigsh(K, k=K_PAIRS, M=M, sigma=sigma, OPinv=c.operator(), which="LM", tol=tol, ncv=ncv)
        finally:
            F.free()
        if len(counters) > 1:  # the estimate's own factorisation was not kept
            c.calls += counters[0].calls
            c.rhs += counters[0].rhs
        return lam, X, c, f"sigma {sigma:.3g}"
    return run


def v_eigsh(sigma_rule, ncv=None, tol=0.0):
    def run(K, M, model, backend):
        scale = stiffness_scale(K, M)
        if sigma_rule == "sigma0":
            sigma = -SHIFT0_RTOL * scale
        elif sigma_rule == "beam":
            sigma = -(2 * math.pi * estimate_lowest_frequency(model) / 2) ** 2
        else:
            sigma = 0.0
        F = factorize((K - sigma * M).tocsr() if sigma else K, backend)
        c = Counted(F)
        try:
            lam, X = sla.eigsh(K, k=K_PAIRS, M=M, sigma=sigma, OPinv=c.operator(), which="LM", tol=tol, ncv=ncv)
        finally:
            F.free()
        return lam, X, c, f"sigma {sigma:.3g}"
    return run


def v_subspace(p, rtol=1e-13, max_iter=200):
    """Block inverse iteration on p vectors with Rayleigh-Ritz, until the k lowest Ritz values move
    by less than rtol (relative) from one step to the next."""
    def run(K, M, model, backend):
        n = K.shape[0]
        with shifted_factor(K, M, backend) as (sigma, c):
            X = np.random.default_rng(0).standard_normal((n, p))
            old = None
            for it in range(1, max_iter + 1):
                X = c.solve(M @ X)
                lam, _, _, X = _ritz(X, K, M, K_PAIRS)
                if old is not None and np.max(np.abs(lam / old - 1)) < rtol:
                    break
                old = lam
        return lam, X[:, :K_PAIRS], c, f"{it} iterations"
    return run


def v_block_krylov(b, steps, rho=1e-8, max_restarts=10):
    """Block shift-invert Krylov space: blocks V_{j+1} = (K - sigma0 M)^-1 M V_j, M-orthogonalised
    against all earlier blocks (twice), Rayleigh-Ritz on K over the whole space; converged when every
    wanted pair's relative residual ||K x - lam M x|| / (lam ||M x||) is below rho (the eigenvalue
    error is of order rho^2), else restarted from the lowest b Ritz vectors."""
    def run(K, M, model, backend):
        n = K.shape[0]
        with shifted_factor(K, M, backend) as (sigma, c):
            start = np.random.default_rng(0).standard_normal((n, b))
            for restart in range(max_restarts + 1):
                # the first block: one inverse-iteration step from random vectors, or the Ritz vectors
                V = _m_orthonormal(start if restart else c.solve(M @ start), M)
                blocks = [V]
                for _ in range(steps):
                    W = c.solve(M @ blocks[-1])
                    Q = np.hstack(blocks)
                    for _ in range(2):  # classical Gram-Schmidt, twice
                        W = W - Q @ (Q.T @ (M @ W))
                    blocks.append(_m_orthonormal(W, M))
                lam, X, _, Xall = _ritz(np.hstack(blocks), K, M, K_PAIRS)
                if _rel_residual(K, M, X, lam).max() < rho:
                    break
                start = Xall[:, :b]
        return lam, X, c, f"{restart} restarts, basis {sum(B.shape[1] for B in blocks)}"
    return run


def v_lobpcg(blocksize, rho=1e-8, maxiter=100):
    """scipy LOBPCG, preconditioned by the factorisation of K - sigma0 M, started from one inverse-
    iteration step; tol (absolute, on ||K x - lam M x||_2) = rho x the start block's lowest Rayleigh
    quotient x its median ||M x||_2."""
    def run(K, M, model, backend):
        n = K.shape[0]
        with shifted_factor(K, M, backend) as (sigma, c):
            X0 = _m_orthonormal(c.solve(M @ np.random.default_rng(0).standard_normal((n, blocksize))), M)
            lam0, X0, _, _ = _ritz(X0, K, M, blocksize)
            tol = rho * lam0[0] * float(np.median(np.linalg.norm(M @ X0, axis=0)))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                lam, X, hist = sla.lobpcg(K, X0, B=M, M=c.operator(), tol=tol, maxiter=maxiter, largest=False,
                                          retResidualNormsHistory=True)
        order = np.argsort(lam)
        return lam[order][:K_PAIRS], X[:, order][:, :K_PAIRS], c, f"{len(hist)} iterations"
    return run


VARIANTS = [
    ("a1 femgran route before: 5-step estimate, tol 0", v_femgran_route()),
    ("a2 route, shift estimate of 2 steps", v_femgran_route(steps=2)),
    ("a3 route, shift estimate of 1 step", v_femgran_route(steps=1)),
    ("a4 route, eigsh tol 1e-10", v_femgran_route(tol=1e-10)),
    ("a5 femgran now: estimate stops, tol 1e-10", v_femgran_route(tol=1e-10, early_stop=True)),
    ("b1 eigsh sigma0, ncv 25 (default), tol 0", v_eigsh("sigma0")),
    ("b2 eigsh beam-formula sigma, ncv 25, tol 0", v_eigsh("beam")),
    ("b3 eigsh sigma = 0 (K), ncv 25, tol 0", v_eigsh("zero")),
    ("b4 eigsh sigma0, ncv 32, tol 0", v_eigsh("sigma0", ncv=32)),
    ("b5 eigsh sigma0, ncv 40, tol 0", v_eigsh("sigma0", ncv=40)),
    ("b6 eigsh sigma0, ncv 60, tol 0", v_eigsh("sigma0", ncv=60)),
    ("b7 eigsh sigma0, ncv 25, tol 1e-10", v_eigsh("sigma0", tol=1e-10)),
    ("b8 eigsh sigma0, ncv 40, tol 1e-10", v_eigsh("sigma0", ncv=40, tol=1e-10)),
    ("b9 eigsh sigma0, ncv 25, tol 1e-6", v_eigsh("sigma0", tol=1e-6)),
    ("b10 eigsh sigma0, ncv 20, tol 1e-10", v_eigsh("sigma0", ncv=20, tol=1e-10)),
    ("c1 subspace iteration, p = 18", v_subspace(18)),
    ("c2 subspace iteration, p = 24", v_subspace(24)),
    ("c3 subspace iteration, p = 36", v_subspace(36)),
    ("c4 block Krylov, b 12 x 4 steps", v_block_krylov(12, 3)),
    ("c5 block Krylov, b 12 x 5 steps", v_block_krylov(12, 4)),
    ("c6 block Krylov, b 16 x 4 steps", v_block_krylov(16, 3)),
    ("c7 block Krylov, b 8 x 6 steps", v_block_krylov(8, 5)),
    ("d1 lobpcg, block 12", v_lobpcg(12)),
    ("d2 lobpcg, block 16", v_lobpcg(16)),
    ("d3 lobpcg, block 20", v_lobpcg(20)),
]


def reference(K, M, backend):
    """Tight eigsh: sigma0, ncv 80, tol 0."""
    with shifted_factor(K, M, backend) as (sigma, c):
        lam, X = sla.eigsh(K, k=K_PAIRS, M=M, sigma=sigma, OPinv=c.operator(), which="LM", tol=0, ncv=80)
    return np.sort(lam)


def _pardiso_parts(K, M, reps):
    """Factorisation and solve times of PARDISO at each ordering (iparm(2)), on K - sigma0 M."""
    import scipy.sparse as sp

    from femgran.fem.solvers import pardiso_solver

    A = sp.triu((K - (-SHIFT0_RTOL * stiffness_scale(K, M)) * M).tocsr(), format="csr")
    A.sort_indices()
    n = A.shape[0]
    rng = np.random.default_rng(1)
    b1, b12 = rng.standard_normal(n), rng.standard_normal((n, 12))
    rows = []
    for order in (0, 2, 3):
        tf, t1, t12, nnz = [], [], [], None
        for _ in range(reps):
            ps = pardiso_solver(mtype=2)
            ps.set_iparm(1, 1)
            ps.set_iparm(2, order)
            ps.set_iparm(18, -1)  # report nnz(L)
            t0 = time.perf_counter()
            ps.factorize(A)
            tf.append(time.perf_counter() - t0)
            nnz = abs(int(ps.get_iparm(18)))
            ps.set_phase(33)
            ps._call_pardiso(A, np.asfortranarray(b1))  # the first solve after a factorisation pays extra
            for b, ts in ((b1, t1), (b12, t12)):
                for _ in range(3):
                    t0 = time.perf_counter()
                    ps._call_pardiso(A, np.asfortranarray(b))
                    ts.append(time.perf_counter() - t0)
            ps.free_memory(everything=True)
        rows.append((order, statistics.median(tf), min(t1), min(t12), nnz))
    return rows


def one_magnet(key, reps, backend, only=None):
    name, make = MAGNETS[key]
    spec = make()
    model, _ = build_magnet(spec, cache=False)
    K, M = model.reduced()
    print(f"\n== {name}, clamped, default resolution: {K.shape[0]} DOF, nnz(K) {K.nnz}; load {loadavg()}")
    for order, tf, t1, t12, nnz in _pardiso_parts(K, M, reps):
        label = {0: "minimum degree (femgran today)", 2: "METIS nested dissection", 3: "METIS, OpenMP"}[order]
        print(f"  PARDISO iparm(2) = {order} {label:<31} factorise {tf:6.3f} s, solve 1 rhs {t1 * 1e3:6.1f} ms, "
              f"12 rhs {t12 * 1e3:6.1f} ms, nnz(L) {nnz / 1e6:.2f} M")
    t0 = time.perf_counter()
    F = factorize(K, backend)
    t_f = time.perf_counter() - t0
    F.free()
    print(f"  femgran factorize(K) ({F.backend}) {t_f:.3f} s")
    ref = reference(K, M, backend)
    f_ref = np.sqrt(ref) / (2 * math.pi)
    print("  reference (eigsh ncv 80, tol 0): f [Hz] = " + ", ".join(f"{f:.2f}" for f in f_ref))

    # a0: the package's own call, end to end, as it was before issue 22 and as it is now
    for label, before in (("a0 solve_modes(model, 10) before (5-step estimate, tol 0)", True),
                          ("a0 solve_modes(model, 10) now", False)):
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            with old_estimate(before):
                modes = solve_modes(model, N_MODES, backend=backend, **({"tol": 0.0} if before else {}))
            times.append(time.perf_counter() - t0)
        f0 = (modes.unrotated or modes).frequencies  # the computed pairs, not the x/z-rotated ones
        print(f"  {label}: median {statistics.median(times):.3f} s (runs {', '.join(f'{t:.2f}' for t in times)}); "
              "timings_s of the last: " + ", ".join(f"{k} {v:.3f}" for k, v in modes.timings_s.items())
              + f"; df/f vs reference {np.max(np.abs(f0 / f_ref[:N_MODES] - 1)):.1e}; max backward error "
              f"{modes.residuals.max():.1e}")

    head = (f"  {'variant':<48}{'wall s':>8}{'min':>7}{'cpu s':>7}{'solves':>8}{'rhs':>6}{'df/f 10':>9}"
            f"{'df/f 12':>9}{'dl/l a1':>9}{'bwd err':>9}  note")
    chosen = [(label, v) for label, v in VARIANTS if only is None or label.split()[0] in only]
    walls = {label: [] for label, _ in chosen}
    cpus = {label: [] for label, _ in chosen}
    last = {}
    for _ in range(reps):  # round-robin: a burst of load from elsewhere hits every variant alike
        for label, variant in chosen:
            t0, c0 = time.perf_counter(), time.process_time()
            last[label] = variant(K, M, model, backend)
            walls[label].append(time.perf_counter() - t0)
            cpus[label].append(time.process_time() - c0)
    print(head)
    today = None
    results = []
    for label, _ in chosen:
        lam, X, c, note = last[label]
        order = np.argsort(lam)
        lam, X = lam[order], X[:, order]
        X = X / np.sqrt(np.einsum("ij,ij->j", X, M @ X))[None, :]
        bwd = backward_errors(K, M, X, lam).max()
        f = np.sqrt(lam) / (2 * math.pi)
        d10 = np.max(np.abs(f[:N_MODES] / f_ref[:N_MODES] - 1))
        d12 = np.max(np.abs(f / f_ref - 1))
        if today is None:
            today = lam
        dl = np.max(np.abs(lam[:N_MODES] / today[:N_MODES] - 1))
        wall = statistics.median(walls[label])
        results.append((label, wall, d10, dl, bwd))
        print(f"  {label:<48}{wall:8.3f}{min(walls[label]):7.3f}{statistics.median(cpus[label]):7.2f}{c.calls:8d}"
              f"{c.rhs:6d}{d10:9.1e}{d12:9.1e}{dl:9.1e}{bwd:9.1e}  {note}", flush=True)
    base = results[0][1]
    ok = [r for r in results[1:] if r[3] <= 1e-8 and r[4] <= 1e-8]
    if ok:
        best = min(ok, key=lambda r: r[1])
        print(f"  fastest with eigenvalues within 1e-8 of a1 and backward errors <= 1e-8: {best[0]} "
              f"{best[1]:.3f} s against a1's {base:.3f} s ({(1 - best[1] / base) * 100:.0f} % faster)")
    print(f"  load {loadavg()}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--magnets", nargs="+", choices=tuple(MAGNETS), default=list(MAGNETS))
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--variants", nargs="+", default=None, help="only these (by their tag: a1 b1 c4 ...)")
    args = ap.parse_args(argv)
    print(f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, {os.cpu_count()} cores, "
          f"load average {loadavg()}")
    print(f"each variant computes the {K_PAIRS} lowest pairs solve_modes(model, {N_MODES}) computes; wall times are "
          f"medians of {args.reps}, factorisation included; df/f against the reference, dl/l (eigenvalues) "
          f"against variant a1 (the route before issue 22)")
    for key in args.magnets:
        one_magnet(key, args.reps, args.backend, args.variants)
    print(f"\nload average at the end {loadavg()}")


if __name__ == "__main__":
    main()
