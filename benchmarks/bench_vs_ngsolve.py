"""femgran against NGSolve (issue 22): f1 error against wall time on three clamped NdFeB magnets.

For each magnet (D 10 x H 42 mm, D 10 x H 4 mm and the thin disc D 10 x H 1 mm, H/D = 0.1), clamped
at its base (zero displacement on the bottom face, the rest free), material femgran.materials.NDFEB:

* femgran as ``femgran modes --diameter-mm D --height-mm H --support clamped`` runs it (the CLI's own
  command function, in process): default settings with and without its two-level error estimate,
  ``--resolution fine`` with and without it, and, as an extra row, the default run's two levels
  Richardson-extrapolated (with the rate 2 that femgran's estimate assumes);
* femgran ``modes --method axisymmetric`` (the magnet's circumferential harmonics on its meridional section,
  order-4 quads graded toward the clamped edge; ``--resolution fine``: order 6), with and without its
  error estimate;
* NGSolve p2 and p3 (``VectorH1``, curved), and p4 as an extra row, on a mesh graded geometrically
  toward the clamped edge (netgen's hp refinement, the bottom circle marked singular), maxh a fraction
  of min(D, H) (0.4 with 2 hp levels, 0.5 with 3: 4 and 5 mm on the tall magnet), solved by NGSolve's
  shift-and-invert ``ArnoldiSolver`` (sparse Cholesky, shift 0) for ten eigenpairs as femgran computes
  ten modes -- more where f1's residual says ten leave it unconverged (the Arnoldi space does not
  restart; the vectors needed are found in an untimed first solve);
* a p-converged reference f1 (the lowest eigenfrequency): NGSolve on one hp-graded mesh at orders
  4, 5, 6, 7 (or until two successive orders agree to < 1e-6; the tall magnet's is printed beside the
  3549.56 Hz issue 22 quotes), in real arithmetic with the element interiors condensed out (NGSolve's
  sparse Cholesky of the Schur complement, with the harmonic extension and the inner solve, as the
  exact K^-1 operator of SciPy's ARPACK: the uncondensed factor ran out of memory at p = 8 on the
  disc). Its own error is bounded by the difference of its last two orders, printed with it (and the
  ratio of its last two steps: below 1/2, the steps after p7 together are smaller than the last one).

Each row gives the unknowns (free DOF), the wall time (time.perf_counter around mesh + assembly +
solve, the error estimate's second solve included where there is one; imports and first calls are
not timed: each tool runs once untimed first), f1, its error against the reference and femgran's own
error estimate. Wall times are medians of --reps runs, the rows run round-robin (so that a burst of
load hits them alike); femgran's mesh cache points at an empty folder for every run, so every run
meshes. Then, per magnet, the ratio femgran wall / NGSolve p3 wall (the faster p3 row), whether
femgran meets the issue's target (f1 error <= 1e-4 in <= 0.5 x NGSolve p3's wall time) and whether
its error estimate is honest (within 2x of the true error).

The load average is printed at the start, per magnet and at the end: the timings are only as good
as the machine was quiet (the development machine has 2 cores and is shared with CI jobs).

    pip install "femgran[bench]"      # NGSolve, the optional 'bench' extra
    python benchmarks/bench_vs_ngsolve.py [--reps 3] [--ref-orders 4 7 | --frozen-reference] [--magnets tall short disc]
    python benchmarks/bench_vs_ngsolve.py --grading [--ref-hz F] [--reps 2]

It takes about an hour on 2 cores (``--frozen-reference``, the references of the 2026-12-18 run, skips
about 45 minutes of it). ``--grading`` instead measures, on the tall magnet, f1 error against
wall time for each clamped-edge grading of GRADINGS (femgran's linear default, finer edges, size
proportional to the distance as hp refinement grades, and power laws d^0.75, d^0.5) at three sizes.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import statistics
import sys
import tempfile
import time
from contextlib import contextmanager
from importlib import metadata

#: key: (name, D [mm], H [mm]) of the three magnets.
MAGNETS = {"tall": ("tall D 10 x H 42 mm", 10.0, 42.0), "short": ("D 10 x H 4 mm", 10.0, 4.0),
           "disc": ("thin disc D 10 x H 1 mm", 10.0, 1.0)}
#: The tall magnet's reference quoted by issue 22 [Hz]: printed beside ours, never used.
ISSUE_TALL_REFERENCE_HZ = 3549.56
#: The issue's target: f1 error at most this, in at most this fraction of NGSolve p3's wall time.
TARGET_ERROR, TARGET_RATIO = 1e-4, 0.5
#: An error estimate is honest within this factor of the true error.
HONEST_FACTOR = 2.0
#: Modes computed by every solve (femgran modes' default --n).
N_MODES = 10
#: netgen's hp refinement: each level puts the new points this fraction of the way toward the edge.
HP_FACTOR = 0.125
#: NGSolve settings timed: (label, order, maxh / min(D, H), hp levels).
#: The p4 row is an extra: what NGSolve's accuracy near the 1e-4 target costs on the short magnets.
NGSOLVE_SETTINGS = [("NGSolve p2, hp 2 levels", 2, 0.4, 2), ("NGSolve p3, hp 2 levels", 3, 0.4, 2),
                    ("NGSolve p3, hp 3 levels", 3, 0.5, 3), ("NGSolve p4, hp 3 levels (extra)", 4, 0.5, 3)]
#: The reference's mesh: maxh / min(D, H) (see reference_maxh) and hp levels (3 levels and 4 agree to 5e-9
#: on the tall magnet at p = 4-6).
REFERENCE_MAXH, REFERENCE_LEVELS = 0.5, 3
#: Two successive reference orders must agree to this.
REFERENCE_AGREEMENT = 1e-6
#: f1's eigenpair is converged when ||K x - lam M x|| / ||K x|| is below this (on the free DOFs).
ARNOLDI_RESIDUAL_MAX = 1e-8
MAX_ARNOLDI_VECTORS = 80


def require_ngsolve():
    try:
        import ngsolve  # noqa: F401
    except ImportError:
        sys.exit('bench_vs_ngsolve.py needs NGSolve: pip install "femgran[bench]" (the optional "bench" extra)')


# ----------------------------------------------------------------------------------------------- NGSolve

def ngsolve_problem(D_mm: float, H_mm: float, order: int, maxh_mm: float, hp_levels: int, complex_: bool,
                    condense: bool = False):
    """(fes, a, m), the assembled stiffness and mass forms of the clamped cylinder in NGSolve: P``order`` on
    an hp-graded mesh curved to that order (``a.mat`` = K, ``m.mat`` = M; with ``condense`` the element
    interiors are condensed out of ``a.mat``: see :func:`ngsolve_f1_arpack`).

    Lengths in mm (netgen's tolerances are absolute), E in Pa and the mass scaled by 1e-6, so the
    eigenvalues are omega^2 in rad^2/s^2. The cylinder's axis is y, its base (y = 0) clamped, as femgran's.
    Call inside ``ngsolve.TaskManager()``.
    """
    import ngsolve as ngs
    from netgen.occ import Cylinder, OCCGeometry, Pnt, Y

    from femgran.materials import NDFEB

    cyl = Cylinder(Pnt(0, 0, 0), Y, r=D_mm / 2, h=H_mm)
    base = cyl.faces.Min(Y)
    base.name = "base"
    if hp_levels:
        base.edges.hpref = 1  # the clamped circle carries the stress singularity
    mesh = ngs.Mesh(OCCGeometry(cyl).GenerateMesh(maxh=maxh_mm))
    if hp_levels:
        mesh.RefineHP(levels=hp_levels, factor=HP_FACTOR)
    mesh.Curve(order)
    fes = ngs.VectorH1(mesh, order=order, dirichlet="base", complex=complex_)
    u, v = fes.TnT()
    E, nu, rho = NDFEB.E, NDFEB.nu, NDFEB.rho
    mu, lam = E / (2 * (1 + nu)), E * nu / ((1 + nu) * (1 - 2 * nu))
    eps_u, eps_v = ngs.Sym(ngs.Grad(u)), ngs.Sym(ngs.Grad(v))
    a = ngs.BilinearForm(fes, symmetric=True, condense=condense)
    a += (2 * mu * ngs.InnerProduct(eps_u, eps_v) + lam * ngs.Trace(eps_u) * ngs.Trace(eps_v)) * ngs.dx
    m = ngs.BilinearForm(fes, symmetric=True)
    m += rho * 1e-6 * u * v * ngs.dx  # mm -> m: omega^2 = K / (1e-6 M)
    a.Assemble()
    m.Assemble()
    return fes, a, m


def ngsolve_f1(D_mm: float, H_mm: float, order: int, maxh_mm: float, hp_levels: int, n_vectors: int = N_MODES) -> dict:
    """f1 [Hz] by NGSolve's shift-and-invert ``ArnoldiSolver`` (sparse Cholesky, shift 0).

    ``n_vectors`` eigenpairs nearest the shift (a Krylov space of 2 n_vectors + 1, no restart).
    ArnoldiSolver works on complex vectors: the space is complex (the matrices stay real-valued).
    """
    import ngsolve as ngs

    t0 = time.perf_counter()
    with ngs.TaskManager():
        fes, a, m = ngsolve_problem(D_mm, H_mm, order, maxh_mm, hp_levels, complex_=True)
        K, M = a.mat, m.mat
        gf = ngs.GridFunction(fes, multidim=n_vectors)
        lams = ngs.ArnoldiSolver(K, M, fes.FreeDofs(), list(gf.vecs), shift=0.0, inverse="sparsecholesky")
    wall = time.perf_counter() - t0
    # Arnoldi does not restart: the Ritz values of its last vectors need not have converged (nor be > 0)
    lams = [complex(x).real for x in lams]
    i = min((j for j in range(len(lams)) if lams[j] > 0), key=lams.__getitem__)
    return {"f1": math.sqrt(lams[i]) / (2 * math.pi), "ndof": int(sum(fes.FreeDofs())), "wall": wall,
            "residual": _residual(ngs, K, M, fes.FreeDofs(), gf.vecs[i], lams[i]), "vectors": n_vectors}


def converged_ngsolve_f1(D_mm, H_mm, order, maxh_mm, hp_levels, n_vectors: int = N_MODES) -> dict:
    """:func:`ngsolve_f1` with the Arnoldi space doubled until f1's residual is below ARNOLDI_RESIDUAL_MAX.

    ArnoldiSolver does not restart: where the spectrum above f1 is dense (the thin disc) ten vectors
    leave f1 unconverged (errors up to 1e-3 measured), and a user would ask for more.
    """
    while True:
        r = ngsolve_f1(D_mm, H_mm, order, maxh_mm, hp_levels, n_vectors)
        if r["residual"] <= ARNOLDI_RESIDUAL_MAX or n_vectors >= MAX_ARNOLDI_VECTORS:
            return r
        n_vectors *= 2


def _residual(ngs, K, M, free, x, lam) -> float:
    """||K x - lam M x|| / ||K x|| on the free DOFs: how well the eigensolver converged this pair."""
    P = ngs.Projector(free, True)
    Kx, Mx = K.CreateColVector(), M.CreateColVector()
    Kx.data = P * (K * x)
    Mx.data = P * (M * x)
    r = Kx.CreateVector()
    r.data = Kx - float(lam) * Mx  # a NumPy scalar times a BaseVector would make an array
    return ngs.Norm(r) / ngs.Norm(Kx)


def ngsolve_f1_arpack(D_mm: float, H_mm: float, order: int, maxh_mm: float, hp_levels: int,
                      n_modes: int = N_MODES) -> dict:
    """f1 [Hz] of the same NGSolve problem in real arithmetic, the element interiors condensed out.

    K is assembled with ``condense=True``: NGSolve eliminates every element's interior (bubble) DOFs
    element by element, and factorises (sparse Cholesky, real: half the memory and work of the
    complex one ArnoldiSolver needs) only the Schur complement on the vertex, edge and face DOFs. The
    exact K^-1 is then ``(I + E) S^-1 (I + E^T) + K_ii^-1`` (E the harmonic extension, K_ii^-1 the
    element-local inner solve): at p = 7 on the thin disc the factor that ran out of memory at p = 8
    shrinks to a third. That K^-1 and the (full) M are SciPy ARPACK's shift-invert Lanczos operators
    (sigma = 0, restarted to convergence). The residual reported is ||x - lam K^-1 M x|| / ||x||
    (K itself is not held uncondensed)."""
    import ngsolve as ngs
    import numpy as np
    import scipy.sparse.linalg as sla

    t0 = time.perf_counter()
    with ngs.TaskManager():
        fes, a, m = ngsolve_problem(D_mm, H_mm, order, maxh_mm, hp_levels, complex_=False, condense=True)
        M = m.mat
        invS = a.mat.Inverse(fes.FreeDofs(coupling=True), inverse="sparsecholesky")
        ext = ngs.IdentityMatrix() + a.harmonic_extension
        extT = ngs.IdentityMatrix() + a.harmonic_extension_trans
        Kinv = ext @ invS @ extT + a.inner_solve
        free_bits = fes.FreeDofs()
        free = np.array([free_bits[i] for i in range(fes.ndof)], dtype=bool)
        x, y = M.CreateColVector(), M.CreateColVector()

        def apply(op, vec):
            x.FV().NumPy()[:] = 0.0
            x.FV().NumPy()[free] = vec
            y.data = op * x
            return y.FV().NumPy()[free].copy()

        def unused(vec):
            raise RuntimeError("shift-invert ARPACK does not apply K")

        n = int(free.sum())
        op = lambda f: sla.LinearOperator((n, n), matvec=f, dtype=float)  # noqa: E731
        lams, vecs = sla.eigsh(op(unused), k=n_modes, M=op(lambda vec: apply(M, vec)), sigma=0.0,
                               OPinv=op(lambda vec: apply(Kinv, vec)))
        i = int(np.argmin(lams))
        xi = vecs[:, i]
        residual = float(np.linalg.norm(xi - lams[i] * apply(Kinv, apply(M, xi))) / np.linalg.norm(xi))
    wall = time.perf_counter() - t0
    return {"f1": math.sqrt(lams[i]) / (2 * math.pi), "ndof": n, "wall": wall, "residual": residual}


def reference_f1(D_mm: float, H_mm: float, start_order: int, max_order: int) -> dict:
    """The p-converged f1: NGSolve on one hp-graded mesh at orders start_order, start_order + 1, ... until two
    successive orders agree to REFERENCE_AGREEMENT (or max_order); the highest order's value.

    Its own error is bounded by the last two orders' difference ``agreement`` (p-refinement on an
    hp-graded mesh converges exponentially: the last step is larger than all the steps after it
    together once the ratio of successive steps, ``step_ratio``, is below 1/2). Solved in real
    arithmetic, the element interiors condensed (:func:`ngsolve_f1_arpack`): the complex
    factorisation ArnoldiSolver needs took 8.5 GB at p = 6 on the thin disc, and the uncondensed real
    one ran out of memory at p = 8."""
    import ngsolve as ngs

    ngs.SetHeapSize(int(1e9))  # p >= 7 overflows the default local heap of the assembly
    maxh = reference_maxh(D_mm, H_mm)
    runs = []
    for p in range(start_order, max_order + 1):
        runs.append((p, ngsolve_f1_arpack(D_mm, H_mm, p, maxh, REFERENCE_LEVELS, n_modes=4)))
        if len(runs) > 1 and abs(runs[-1][1]["f1"] / runs[-2][1]["f1"] - 1) < REFERENCE_AGREEMENT:
            break
    f = [r["f1"] for _, r in runs]
    agreement = abs(f[-1] / f[-2] - 1) if len(f) > 1 else math.inf
    step_ratio = abs((f[-1] - f[-2]) / (f[-2] - f[-3])) if len(f) > 2 and f[-2] != f[-3] else math.nan
    return {"f1": f[-1], "runs": runs, "maxh": maxh, "agreement": agreement, "step_ratio": step_ratio}


def reference_maxh(D_mm: float, H_mm: float) -> float:
    """The reference mesh's maxh [mm]: half the thinner dimension, but no finer than D/5 (the thin disc's
    elements are then wider than thick: at p >= 5 that costs no accuracy, and halves the DOF)."""
    return max(REFERENCE_MAXH * min(D_mm, H_mm), D_mm / 5)


# ----------------------------------------------------------------------------------------------- femgran

@contextmanager
def empty_mesh_cache():
    """femgran's user cache pointed at a new empty folder: the run meshes as a first run does."""
    old = os.environ.get("FEMGRAN_CACHE_DIR")
    with tempfile.TemporaryDirectory(prefix="femgran-bench-") as folder:
        os.environ["FEMGRAN_CACHE_DIR"] = folder
        try:
            yield
        finally:
            if old is None:
                os.environ.pop("FEMGRAN_CACHE_DIR", None)
            else:
                os.environ["FEMGRAN_CACHE_DIR"] = old


def modes_args(D_mm: float, H_mm: float, *options: str):
    """The parsed command line ``femgran modes --diameter-mm D --height-mm H --support clamped OPTIONS --json``."""
    from femgran.cli import build_parser

    argv = ["modes", "--diameter-mm", f"{D_mm:g}", "--height-mm", f"{H_mm:g}", "--support", "clamped", *options,
            "--json"]
    args = build_parser(("magnet",)).parse_args(argv)
    args.out = None  # what femgran.cli._run_command does without --out
    return args


def femgran_modes(D_mm: float, H_mm: float, *options: str) -> dict:
    """``femgran modes`` (the CLI's own command function): f1, DOF, its error estimate (None without one)."""
    args = modes_args(D_mm, H_mm, *options)
    with empty_mesh_cache():
        t0 = time.perf_counter()
        result = args.func(args)
        wall = time.perf_counter() - t0
    return {"f1": result["f_flex1_Hz"], "ndof": result["ndof"], "wall": wall,
            "estimate": result.get("f_flex1_error_estimate_rel"), "lowest_Hz": result["modes"][0]["f_Hz"]}


def femgran_richardson(D_mm: float, H_mm: float, *options: str) -> dict:
    """femgran's two levels (the default solve and the 1.5x coarser one of its error estimate) extrapolated.

    The same calls as ``cmd_modes`` and its ``_f1_error`` (femgran.cli.magnet), the coarse f1 kept:
    f_R = f + (f - f_coarse) / (1.5^2 - 1), the rate 2 that femgran.fem.solution.two_level_error assumes
    (so |f_R - f| / f is exactly the estimate femgran reports).
    """
    from femgran.cli._options import magnet_from_args
    from femgran.fem.magnet import build_magnet
    from femgran.fem.modes import solve_modes
    from femgran.fem.solution import coarse_spec, two_level_error

    args = modes_args(D_mm, H_mm, *options)
    t0 = time.perf_counter()
    spec = magnet_from_args(args)
    model, _ = build_magnet(spec, cache=False)
    f1 = solve_modes(model, args.n, backend=args.backend, classify="beam").first_flexural_Hz()
    coarse, _ = build_magnet(coarse_spec(spec, 1.5), cache=False)
    fc = solve_modes(coarse, min(args.n, 4), backend=args.backend).first_flexural_Hz()
    wall = time.perf_counter() - t0
    return {"f1": f1 + (f1 - fc) / (1.5**2 - 1), "ndof": model.ndof, "wall": wall, "estimate": None,
            "fine_f1": f1, "fine_estimate": two_level_error(f1, fc, 1.5)}


# ----------------------------------------------------------------------------------------------- grading

#: The clamped-edge gradings measured by --grading (label, edge size / h, edge_power: None = femgran's
#: default linear Threshold; 1 = size proportional to the distance from the edge, as hp refinement grades).
GRADINGS = [("linear, edge h/8 (femgran's default)", 1 / 8, None),
            ("linear, edge h/32", 1 / 32, None),
            ("geometric (size ~ d), edge h/8", 1 / 8, 1.0),
            ("geometric (size ~ d), edge h/32", 1 / 32, 1.0),
            ("power (size ~ d^0.75), edge h/32", 1 / 32, 0.75),
            ("power (size ~ d^0.5), edge h/32", 1 / 32, 0.5)]
#: Element sizes of --grading, as fractions of the default h (the default's own wall time, and less).
GRADING_SIZES = (1.5, 1.0, 0.8)


def femgran_graded(D_mm: float, H_mm: float, h_factor: float, edge_factor: float, power) -> dict:
    """f1 of the clamped magnet at h = h_factor x default, the clamped edge graded as asked
    (CylinderSpec.edge_size = edge_factor x h, edge_power), and its two-level estimate (the same grading
    1.5x coarser, as femgran modes estimates). Wall = mesh + assembly + 10 modes (+ the coarse level's 4)."""
    from dataclasses import replace

    from femgran.fem.elasticity import assemble_elasticity
    from femgran.fem.magnet import MagnetSpec
    from femgran.fem.meshing import mesh_cylinder
    from femgran.fem.modes import solve_modes
    from femgran.fem.solution import two_level_error

    base = MagnetSpec(diameter=D_mm * 1e-3, height=H_mm * 1e-3)
    h = h_factor * base.cylinder().mesh_size

    def solve(hh, n):
        spec = replace(base, mesh_size=hh)
        cyl = replace(spec.cylinder(), edge_size=edge_factor * hh, edge_power=power)
        model = assemble_elasticity(mesh_cylinder(cyl, cache=False), spec.materials(), clamp=("base",))
        return solve_modes(model, n, classify="beam").first_flexural_Hz(), model.ndof

    t0 = time.perf_counter()
    f1, ndof = solve(h, N_MODES)
    wall = time.perf_counter() - t0
    fc, _ = solve(1.5 * h, 4)
    return {"f1": f1, "ndof": ndof, "wall": wall, "wall_with_estimate": time.perf_counter() - t0,
            "estimate": two_level_error(f1, fc, 1.5)}


def bench_grading(ref_hz, reps: int, ref_orders: tuple) -> None:
    """The tall magnet's f1 error against wall time for each clamped-edge grading of GRADINGS."""
    name, D, H = MAGNETS["tall"]
    print(f"\n## grading toward the clamped edge, {name} ({load()})", flush=True)
    if ref_hz is None:
        ref = reference_f1(D, H, *ref_orders)
        ref_hz = ref["f1"]
        print(f"reference f1 = {ref_hz:.6f} Hz (last two orders differ by {ref['agreement']:.1e})")
    else:
        print(f"reference f1 = {ref_hz:.6f} Hz (given)")
    rows = [(f"{label}, h = {hf:g} x default", lambda hf=hf, e=e, pw=pw: femgran_graded(D, H, hf, e, pw))
            for label, e, pw in GRADINGS for hf in GRADING_SIZES]
    femgran_graded(D, H, 1.0, 1 / 8, None)  # warm-up
    rows = interleaved_medians(rows, reps)
    print(f"\n| grading, size | DOF | wall (s), median of {reps} [min-max] | with estimate (s) | f1 (Hz) | f1 error "
          "| estimate | est/err |")
    print("|---|---|---|---|---|---|---|---|")
    for label, r in rows:
        err = abs(r["f1"] / ref_hz - 1)
        print(f"| {label} | {r['ndof']} | {r['wall']:.2f} [{r['wall_min']:.2f}-{r['wall_max']:.2f}] | "
              f"{r['wall_with_estimate']:.2f} | {r['f1']:.4f} | {err:.1e} | {r['estimate']:.1e} | "
              f"{r['estimate'] / err:.2f} |", flush=True)


# ----------------------------------------------------------------------------------------------- the table

def interleaved_medians(rows, reps: int) -> list:
    """Run every row's function ``reps`` times, round-robin (a burst of load hits every row alike);
    each row's last result with its wall time replaced by the median (and the min and max kept)."""
    walls = {label: [] for label, _ in rows}
    last = {}
    for _ in range(reps):
        for label, fn in rows:
            last[label] = fn()
            walls[label].append(last[label]["wall"])
    return [(label, dict(last[label], wall=statistics.median(walls[label]), wall_min=min(walls[label]),
                         wall_max=max(walls[label]))) for label, _ in rows]


def load() -> str:
    return "load average (1, 5, 15 min) " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def honesty(estimate, error) -> str:
    if estimate is None:
        return ""
    r = estimate / error
    if r < 1 / HONEST_FACTOR:
        return f"est/err {r:.2f}: NOT honest (below the true error by more than {HONEST_FACTOR:g}x)"
    if r > HONEST_FACTOR:
        return f"est/err {r:.2f}: safe, but not within {HONEST_FACTOR:g}x (over-estimates)"
    return f"est/err {r:.2f}: honest (within {HONEST_FACTOR:g}x)"


FEMGRAN_ROWS = [("femgran default (with its error estimate)", ()),
                ("femgran default, --no-error-estimate", ("--no-error-estimate",)),
                ("femgran --resolution fine (with estimate)", ("--resolution", "fine")),
                ("femgran --resolution fine --no-error-estimate", ("--resolution", "fine", "--no-error-estimate")),
                ("femgran --method axisymmetric (with its error estimate)", ("--method", "axisymmetric")),
                ("femgran --method axisymmetric --no-error-estimate", ("--method", "axisymmetric",
                                                                       "--no-error-estimate")),
                ("femgran --method axisymmetric --resolution fine (with estimate)",
                 ("--method", "axisymmetric", "--resolution", "fine"))]
DEFAULT_ROW, RICHARDSON_ROW = FEMGRAN_ROWS[0][0], "femgran default, 2 levels Richardson (extra)"
AXISYMMETRIC_ROW = FEMGRAN_ROWS[4][0]
#: --frozen-reference: the p7 references [Hz] of the 2026-12-18 run (docs/validation.md), each with its relative
#: error bound (|f_p7 / f_p6 - 1|): the hour the reference takes is skipped.
FROZEN_REFERENCES = {"tall": (3549.557615, 2.0e-7), "short": (155865.3403, 1.1e-6), "disc": (692654.6537, 2.8e-6)}


def bench_magnet(name: str, D: float, H: float, reps: int, ref_orders: tuple, frozen=None,
                 axisymmetric_only: bool = False) -> dict:
    """Time every row on one magnet, compute its reference (or take ``frozen`` = (f1, bound)), print its table
    and verdicts; ``axisymmetric_only``: only femgran's axisymmetric rows and NGSolve's p3 rows."""
    print(f"\n## {name}, clamped base  ({load()} at its start)", flush=True)
    if frozen is not None:
        ref = {"f1": frozen[0]}
        print(f"reference f1 = {frozen[0]:.6f} Hz, frozen from the 2026-12-18 run (NGSolve p7; its error <= "
              f"{frozen[1]:.1e})", flush=True)
    else:
        ref = reference_f1(D, H, *ref_orders)
        for p, r in ref["runs"]:
            print(f"reference run: NGSolve p{p}, hp {REFERENCE_LEVELS} levels, maxh {ref['maxh']:g} mm: "
                  f"{r['ndof']} DOF, {r['wall']:.1f} s, f1 = {r['f1']:.7f} Hz (residual {r['residual']:.1e})")
        ok = f"agree to < {REFERENCE_AGREEMENT:g}" if ref["agreement"] < REFERENCE_AGREEMENT else \
            f"DO NOT agree to {REFERENCE_AGREEMENT:g}: the errors below are uncertain at that level"
        beside = f"; issue 22 quotes {ISSUE_TALL_REFERENCE_HZ} Hz" if H / D > 2 else ""
        print(f"reference f1 = {ref['f1']:.6f} Hz (p{ref['runs'][-2][0]} and p{ref['runs'][-1][0]} differ by "
              f"{ref['agreement']:.1e}: {ok}; ratio of the last two steps {ref['step_ratio']:.2f}{beside})",
              flush=True)

    rows = [(label, lambda options=options: femgran_modes(D, H, *options)) for label, options in FEMGRAN_ROWS
            if "axisymmetric" in label or not axisymmetric_only]
    if not axisymmetric_only:
        rows.append((RICHARDSON_ROW, lambda: femgran_richardson(D, H)))
    for label, p, maxh_factor, levels in NGSOLVE_SETTINGS:
        if axisymmetric_only and p != 3:
            continue
        maxh = maxh_factor * min(D, H)
        # the Arnoldi space f1 needs here, found once (untimed; the first solve is the tool's warm-up)
        n = converged_ngsolve_f1(D, H, p, maxh, levels)["vectors"]
        rows.append((f"{label}, maxh {maxh:g} mm, {n} Arnoldi vectors",
                     lambda p=p, maxh=maxh, levels=levels, n=n: ngsolve_f1(D, H, p, maxh, levels, n)))
    rows = interleaved_medians(rows, reps)

    ref_f1 = ref["f1"]
    print(f"\n| tool / setting | DOF | wall (s), median of {reps} [min-max] | f1 (Hz) | f1 error | femgran's estimate |")
    print("|---|---|---|---|---|---|")
    for label, r in rows:
        r["error"] = abs(r["f1"] / ref_f1 - 1)
        est = "" if r.get("estimate") is None else f"{r['estimate']:.1e}"
        print(f"| {label} | {r['ndof']} | {r['wall']:.2f} [{r['wall_min']:.2f}-{r['wall_max']:.2f}] | "
              f"{r['f1']:.4f} | {r['error']:.1e} | {est} |")
    res = ", ".join(f"{r['residual']:.0e}" for _, r in rows if "residual" in r)
    print(f"NGSolve rows' Arnoldi residuals of f1 (||Kx - lam Mx|| / ||Kx||): {res}")
    if any(abs(r["lowest_Hz"] / r["f1"] - 1) > 1e-12 for _, r in rows if "lowest_Hz" in r):
        print("note: femgran's first flexural mode is not its lowest mode here (f1 compared is the flexural one)")
    by_label = dict(rows)
    rich, base = by_label.get(RICHARDSON_ROW), by_label.get(DEFAULT_ROW)
    if rich is not None and (abs(rich["fine_f1"] / base["f1"] - 1) > 1e-9
                             or abs(rich["fine_estimate"] / base["estimate"] - 1) > 1e-6):
        print("note: the Richardson row's two levels do not reproduce femgran modes' f1 and estimate")

    p3_label, p3 = min(((label, r) for label, r in rows if label.startswith("NGSolve p3")), key=lambda lr: lr[1]["wall"])
    print(f"\nagainst the faster NGSolve p3 row ({p3_label}: {p3['wall']:.2f} s, f1 error {p3['error']:.1e}):")
    verdicts = {}
    for label, r in rows:
        if not label.startswith("femgran"):
            continue
        ratio = r["wall"] / p3["wall"]
        meets = r["error"] <= TARGET_ERROR and ratio <= TARGET_RATIO
        verdicts[label] = (ratio, meets)
        why = ([f"error {r['error']:.1e} > {TARGET_ERROR:g}"] if r["error"] > TARGET_ERROR else []) + (
            [f"ratio {ratio:.2f} > {TARGET_RATIO:g}"] if ratio > TARGET_RATIO else [])
        line = (f"  {label}: femgran_wall / NGSolve_p3_wall = {ratio:.2f}; target (error <= {TARGET_ERROR:g} in "
                f"<= {TARGET_RATIO:g}x): {'MET' if meets else 'not met (' + ', '.join(why) + ')'}")
        if r.get("estimate") is not None:
            line += f"; estimate {honesty(r['estimate'], r['error'])}"
        print(line)
    return {"name": name, "reference": ref, "rows": rows, "verdicts": verdicts}


def versions() -> str:
    import ngsolve

    def v(dist):
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "not installed"

    return (f"femgran {v('femgran')} (scikit-fem {v('scikit-fem')}, scipy {v('scipy')}, numpy {v('numpy')}, "
            f"gmsh {v('gmsh')}, pypardiso {v('pypardiso')}); NGSolve {ngsolve.__version__} "
            f"(netgen-mesher {v('netgen-mesher')}); Python {sys.version.split()[0]}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=3, help="timed runs per row, the median reported (%(default)s)")
    ap.add_argument("--ref-orders", type=int, nargs=2, default=[4, 7], metavar=("P_START", "P_MAX"),
                    help="the reference's NGSolve orders: from P_START up until two agree, at most P_MAX (%(default)s)")
    ap.add_argument("--magnets", nargs="+", choices=tuple(MAGNETS), default=list(MAGNETS),
                    help="which magnets (%(default)s)")
    ap.add_argument("--grading", action="store_true",
                    help="instead: the tall magnet's f1 error against wall time per clamped-edge grading (GRADINGS)")
    ap.add_argument("--ref-hz", type=float, default=None,
                    help="with --grading: the tall magnet's reference f1 [Hz] (else computed)")
    ap.add_argument("--frozen-reference", action="store_true",
                    help="take each magnet's reference f1 from the 2026-12-18 run (FROZEN_REFERENCES) instead of "
                         "computing it (about 45 of the run's 60 minutes)")
    ap.add_argument("--axisymmetric-only", action="store_true",
                    help="time only femgran's --method axisymmetric rows and NGSolve's p3 rows (a few minutes)")
    args = ap.parse_args()
    require_ngsolve()
    if args.grading:
        print(f"# femgran's clamped-edge grading (issue 22), {datetime.date.today().isoformat()}; {load()}")
        print(versions())
        bench_grading(args.ref_hz, args.reps, tuple(args.ref_orders))
        print(f"at the end: {load()}")
        return
    start = load()
    print(f"# femgran against NGSolve (issue 22), {datetime.date.today().isoformat()}")
    print(f"{os.cpu_count()} cores; at the start: {start}")
    print("the machine is shared (CI jobs run beside this): the timings were taken under that load, read them with it")
    print(versions())
    print("warm-up (untimed): one femgran modes run and one NGSolve p2 solve", flush=True)
    femgran_modes(10.0, 4.0)
    ngsolve_f1(10.0, 4.0, 2, 1.6, 2)
    results = [bench_magnet(*MAGNETS[key], args.reps, tuple(args.ref_orders),
                            FROZEN_REFERENCES[key] if args.frozen_reference else None, args.axisymmetric_only)
               for key in args.magnets]

    for row in (AXISYMMETRIC_ROW,) if args.axisymmetric_only else (DEFAULT_ROW, AXISYMMETRIC_ROW):
        print(f"\n## summary: {row} against the faster NGSolve p3 row")
        for res in results:
            ratio, meets = res["verdicts"][row]
            r = dict(res["rows"])[row]
            print(f"  {res['name']}: f1 error {r['error']:.1e}, femgran_wall / NGSolve_p3_wall = {ratio:.2f}: "
                  f"target {'MET' if meets else 'not met'}; estimate {honesty(r['estimate'], r['error'])}")
    met = [f"{res['name']}: {label}" for res in results for label, (_, m) in res["verdicts"].items() if m]
    print("femgran settings meeting the target: " + ("; ".join(met) if met else "none"))
    print(f"at the start: {start}; at the end: {load()}")


if __name__ == "__main__":
    main()
