"""What a dispersion tells: band gaps, zero-group-velocity points, the lower gap edge and its fit.

A ZGV point is an interior extremum of a band, found by root finding on the
Hellmann–Feynman group velocity, not read off a grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from .bands import _TWO_PI, Bands, _Block, _prepare_blocks, _solve_block, solve_bands, solve_frequencies
from .cell import BlochCell, bead_chain_cell
from .contact import ChainSetup, paper_setup

__all__ = ["ZGVPoint", "Dispersion", "find_zgv", "band_gaps", "analyse_dispersion", "lower_gap_edge_Hz",
           "fit_substrate_shear", "lowest_k0_Hz"]


@dataclass(frozen=True)
class ZGVPoint:
    """A zero-group-velocity point: interior extremum of a band.

    Attributes
    ----------
    plane : str
    band : int
        0-based index of the band within its plane, sorted by frequency.
    k : float
        Wavenumber [rad/m].
    k_pi_over_a : float
    f_Hz : float
    """

    plane: str
    band: int
    k: float
    k_pi_over_a: float
    f_Hz: float


def _block_by_name(cell: BlochCell, plane: str) -> _Block:
    for b in _prepare_blocks(cell):
        if b.name == plane:
            return b
    raise ValueError(f"unknown plane {plane!r}; this cell has {[n for n, _ in cell.blocks()]}")


def find_zgv(cell: BlochCell, plane: str, nk: int = 201) -> list[ZGVPoint]:
    """Zero-group-velocity points of one plane, by root finding on d omega / d k.

    Sign changes of the Hellmann–Feynman group velocity of each band (sorted
    within the plane) on a grid of ``nk`` points over (0, pi/a) are refined with
    Brent's method. A sign change where the velocity jumps instead of passing
    through zero (a band crossing, where the sorted bands swap) is rejected.
    """
    b = _block_by_name(cell, plane)
    a = cell.lattice_constant
    ka = np.linspace(0.0, math.pi, nk)[1:-1]
    lam, _, dlam = _solve_block(b, ka)
    out = []

    def vel(x, band):
        l, _, d = _solve_block(b, np.array([x]))
        return d[0, band]

    for band in range(lam.shape[1]):
        v = dlam[:, band]
        vmax = np.abs(v).max()
        if vmax == 0:
            continue
        sgn = np.sign(v)
        for i in np.flatnonzero(sgn[:-1] * sgn[1:] < 0):
            root = optimize.brentq(vel, ka[i], ka[i + 1], args=(band,), xtol=1e-13, rtol=1e-13)
            if abs(vel(root, band)) > 1e-6 * vmax:
                continue  # velocity jumps: a crossing of sorted bands, not an extremum
            l, _, _ = _solve_block(b, np.array([root]), vectors=False)
            f = cell.omega_ref * math.sqrt(l[0, band]) / _TWO_PI
            out.append(ZGVPoint(plane, band, root / a, root / math.pi, f))
    return out


def _merge_intervals(iv: list[tuple[float, float]]) -> list[tuple[float, float]]:
    iv = sorted(iv)
    out = [list(iv[0])]
    for lo, hi in iv[1:]:
        if lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [tuple(x) for x in out]


def _band_ranges(f: np.ndarray, zgv: list[ZGVPoint]) -> list[tuple[float, float]]:
    """(min, max) of each band from its grid frequencies f (nk, nb) and its refined ZGV extrema."""
    ranges = []
    for band in range(f.shape[1]):
        vals = list(f[:, band]) + [z.f_Hz for z in zgv if z.band == band]
        ranges.append((min(vals), max(vals)))
    return ranges


def _gaps_from_ranges(ranges: list[tuple[float, float]]) -> list[tuple[float, float]]:
    merged = _merge_intervals(ranges)
    gaps = []
    # a band starting at the square root of round-off in omega^2 (~1e-8 of the top) is no gap
    if merged[0][0] > 1e-6 * merged[-1][1]:
        gaps.append((0.0, merged[0][0]))
    for (_, hi), (lo, _) in zip(merged[:-1], merged[1:]):
        gaps.append((hi, lo))
    return gaps


def band_gaps(cell: BlochCell, plane: str | None = None, nk: int = 201) -> list[tuple[float, float]]:
    """Frequency intervals [Hz] with no propagating wave in a plane (or in all, ``plane=None``).

    Band extremes come from k = 0, k = pi/a, the grid and the refined ZGV points
    (interior extrema), so gap edges at a ZGV are located to root-finding accuracy.
    A gap starting at 0 Hz is included.
    """
    planes = [plane] if plane is not None else [n for n, _ in cell.blocks()]
    ranges = []
    for p in planes:
        zgv = find_zgv(cell, p, nk)  # also rejects an unknown plane
        f = solve_frequencies(cell, np.linspace(0.0, math.pi / cell.lattice_constant, nk))[p]
        ranges += _band_ranges(f, zgv)
    return _gaps_from_ranges(ranges)


@dataclass(frozen=True, eq=False)
class Dispersion:
    """Bands on k in [0, pi/a] with their gaps and ZGV points.

    Attributes
    ----------
    bands : Bands
    gaps : dict of str to list of (float, float)
        Band gaps [Hz] per plane.
    gaps_overall : list of (float, float)
        Frequencies [Hz] where no plane propagates.
    zgv : dict of str to list of ZGVPoint
    """

    bands: Bands
    gaps: dict
    gaps_overall: list
    zgv: dict


def analyse_dispersion(cell: BlochCell, nk: int = 201, planes: list[str] | None = None) -> Dispersion:
    """Bands on ``nk`` points over [0, pi/a], with gaps and ZGV points per plane.

    Parameters
    ----------
    cell : BlochCell
    nk : int
        Number of k-points (>= 3).
    planes : list of str, optional
        Solve only these planes (all by default); the others are never solved.
    """
    if nk < 3:
        raise ValueError(f"nk must be >= 3, got {nk}")
    k = np.linspace(0.0, math.pi / cell.lattice_constant, nk)
    bands = solve_bands(cell, k, planes=planes)
    names = list(bands.plane_names)
    zgv, gaps, ranges = {}, {}, []
    for p in names:
        zgv[p] = find_zgv(cell, p, nk)
        r = _band_ranges(bands.in_plane(p).frequencies, zgv[p])  # the grid already solved
        gaps[p] = _gaps_from_ranges(r)
        ranges += r
    return Dispersion(bands=bands, gaps=gaps, gaps_overall=_gaps_from_ranges(ranges), zgv=zgv)


def lowest_k0_Hz(cell: BlochCell, plane: str = "sagittal", substrate=None) -> float:
    """Lowest frequency [Hz] at k = 0 of one plane's DOFs, the bead's substrate contact replaced by
    ``substrate`` if given (a SubstrateStiffness): the lower gap edge of a chain whose band bottom is at k = 0."""
    idx = np.array([i for i, p in enumerate(cell.dof_planes) if p == plane])
    if idx.size == 0:
        raise ValueError(f"this cell has no {plane} DOFs")
    K = (cell.intra_stiffness(substrate) + cell.K1 + cell.K1.T)[np.ix_(idx, idx)]
    s = 1.0 / np.sqrt(cell.mass[idx])
    lam = np.linalg.eigvalsh(s[:, None] * K * s[None, :])
    return math.sqrt(max(lam[0], 0.0)) / _TWO_PI


def lower_gap_edge_Hz(setup: ChainSetup, nk: int = 129) -> float:
    """Upper edge [Hz] of the sagittal gap that starts at 0 Hz (the lowest sagittal frequency).

    The minimum of the lowest sagittal band over k in [0, pi/a]: the grid minimum,
    refined by bounded minimisation when it lies inside the zone. 0 when K̃_S = 0.
    """
    b = _block_by_name(bead_chain_cell(setup), "sagittal")
    ka = np.linspace(0.0, math.pi, nk)
    lam, _, _ = _solve_block(b, ka, vectors=False)
    i = int(lam[:, 0].argmin())
    lmin = lam[i, 0]
    if 0 < i < nk - 1:
        res = optimize.minimize_scalar(
            lambda x: _solve_block(b, np.array([x]), vectors=False)[0][0, 0],
            bounds=(ka[i - 1], ka[i + 1]), method="bounded", options={"xatol": 1e-12},
        )
        lmin = min(lmin, res.fun)
    return setup.omega0 * math.sqrt(max(lmin, 0.0)) / _TWO_PI


def fit_substrate_shear(gap_edge_Hz: float, setup: ChainSetup | None = None) -> float:
    """The bead–substrate shear stiffness K̃_S [N/m] whose lower sagittal gap edge is ``gap_edge_Hz``.

    Root finding (Brent, on log K̃_S) of ``lower_gap_edge_Hz(setup with K̃_S) - gap_edge_Hz``.

    Parameters
    ----------
    gap_edge_Hz : float
        Measured upper edge of the gap that starts at 0 Hz [Hz], > 0.
    setup : ChainSetup, optional
        All other stiffnesses (default: the paper's chain); its K̃_S is ignored.

    Raises
    ------
    ValueError
        If no K̃_S in [1e-8, 1e8] K_S gives that edge (the edge saturates as K̃_S grows).

    Examples
    --------
    >>> round(fit_substrate_shear(1870.0) / 1e6, 2)
    2.36
    """
    target = float(gap_edge_Hz)
    if not (math.isfinite(target) and target > 0):
        raise ValueError(f"gap edge must be a positive frequency in Hz, got {gap_edge_Hz!r}")
    setup = setup if setup is not None else paper_setup()

    def g(log_eta2):
        return lower_gap_edge_Hz(setup.with_eta2(math.exp(log_eta2))) - target

    lo, hi = math.log(1e-8), math.log(1e8)
    g_hi = g(hi)
    if g_hi < 0:
        raise ValueError(
            f"gap edge {target:.6g} Hz cannot be reached: the lower sagittal gap edge "
            f"saturates at {g_hi + target:.6g} Hz as the substrate shear stiffness grows"
        )
    if g(lo) > 0:
        raise ValueError(f"gap edge {target:.6g} Hz is below what any K̃_S >= 1e-8 K_S gives")
    x = optimize.brentq(g, lo, hi, xtol=1e-14, rtol=1e-13)
    return math.exp(x) * setup.K_S
