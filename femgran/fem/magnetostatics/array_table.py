"""F and F0 of a bead chain on a magnet array over magnet geometries and polarities, each entry cached.

Every entry is one :func:`~femgran.fem.magnetostatics.array.array_force` call, stored in femgran's
result cache (kind ``"array-force"``) under the hash of every input that defines it, read, claimed,
computed on local processes and stored by the same loop as the single bead's table
(:class:`~femgran.fem.magnetostatics.table.CachedEntries`).

The measured forces (F = 10 N, F0 = 4 N, both ± 0.15 N) are two equations for the magnets' unknown
diameter D and height H at a given polarity: :meth:`ArrayForceTable.contour` traces each level over
the (D, H) grid, and the report draws both (:func:`femgran.report.plots.array_force_figure`).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from ..._cache import ResultCache, result_key
from ..._parallel import refuse_in_a_bootstrapping_worker
from .api import _num, _sphere_model
from .array import POLARITIES, ArrayForceResult, array_force
from .model import BR_T, RECOIL_MU, _BEAD_D
from .table import CachedEntries, _sizes

__all__ = ["ArrayForceTable", "array_force_table", "array_entries_to_compute", "ARRAY_CACHE_KIND", "ARRAY_FORMAT", "array_entry_cost"]

ARRAY_CACHE_KIND = "array-force"
#: Bump when an entry's meaning changes (the solver, its defaults, the record's layout).
ARRAY_FORMAT = 3  # 3: Hertz flats rounded to 3 digits; 2: optimiser threshold 0.1 (1: gmsh default 0.3)
#: The largest |force| [N] a cached entry may hold (a 1 m magnet pulls far less on a bead).
_F_MAX_N = 1e5


@dataclass(frozen=True, eq=False)
class ArrayForceTable:
    """F and F0 [N] over polarities x diameters x heights: ``F_N[p, i, j]`` is ``polarities[p]``, ``D_m[i]``, ``H_m[j]``.

    Attributes
    ----------
    polarities : tuple of str
        ``"alternating"`` and/or ``"equal"``.
    D_m, H_m : ndarray
        Magnet diameters and heights [m] (as given).
    beads : int or str
        The chain of every entry (N, or ``"periodic"``).
    F_N, F_error_estimate_rel : ndarray, shape (nP, nD, nH)
        The middle bead's pull onto its magnet and its relative error estimate.
    F0_N, F0_error_estimate_rel : ndarray, shape (nP, nD, nH)
        The middle contact's bead-bead force (> 0: the beads attract) and its relative error
        estimate; NaN where the chain has no F0 (one bead, the periodic cell).
    wall_s : float
        Wall time of the whole table [s] (cache reads included).
    n_cached : int
        Distinct entries read from the cache, not computed by this call.
    """

    polarities: tuple
    D_m: np.ndarray
    H_m: np.ndarray
    beads: object
    F_N: np.ndarray
    F_error_estimate_rel: np.ndarray
    F0_N: np.ndarray
    F0_error_estimate_rel: np.ndarray
    wall_s: float
    n_cached: int

    def contour(self, quantity: str, level: float, polarity: str) -> tuple:
        """((D_mm, H_mm), ...) where ``quantity`` ("F_N" or "F0_N") crosses ``level`` on the grid.

        Along each diameter's column, the height where the quantity crosses the level (linear in
        log H between grid heights); diameters whose column does not cross it are left out. One
        crossing per column (the first from below in H).
        """
        if quantity not in ("F_N", "F0_N"):
            raise ValueError(f"quantity must be 'F_N' or 'F0_N', got {quantity!r}")
        if polarity not in self.polarities:
            raise ValueError(f"polarity {polarity!r} is not in this table ({self.polarities})")
        v = getattr(self, quantity)[self.polarities.index(polarity)]
        lh = np.log(self.H_m)
        out = []
        for i, D in enumerate(self.D_m):
            col = v[i] - level
            for j in range(len(lh) - 1):
                a, b = col[j], col[j + 1]
                if not (np.isfinite(a) and np.isfinite(b)) or a * b > 0 or a == b:
                    continue
                t = a / (a - b)
                out.append((float(D) * 1e3, float(np.exp(lh[j] + t * (lh[j + 1] - lh[j]))) * 1e3))
                break
        return tuple(out)


def array_entry_cost(beads, level: float = 1.0) -> float:
    """Rough seconds of one entry on one core: 5 beads ~60 s at level 1 (two meshes), the periodic cell ~1/4,
    growing as N and as level^-3 (3D)."""
    n = 1.0 if beads == "periodic" else max(1, int(beads)) / 5.0
    return (15.0 if beads == "periodic" else 60.0 * n) / level**3


def _key_inputs(D: float, H: float, polarity: str, kw: dict) -> dict:
    """Every input that defines an entry (validated values, SI): its hash names the entry."""
    if kw["bead_mu_r"] is not None:
        sphere = {"mu_r": float(kw["bead_mu_r"])}
    else:  # the curve's parameters, not its name
        c = _sphere_model(None, kw["bead_bh"])
        sphere = {"Js_T": float(c.Js_T), "mu_i": float(c.mu_i)}
    return {"format": ARRAY_FORMAT, "diameter_m": float(D), "height_m": float(H), "polarity": polarity,
            "beads": kw["beads"], "Br_T": float(kw["Br_T"]), "recoil_mu": float(kw["recoil_mu"]),
            "bead_diameter_m": float(kw["bead_diameter"]), "sphere": sphere, "gap_m": float(kw["gap"]),
            "level": float(kw["level"])}


def _record(r: ArrayForceResult, inputs: dict) -> tuple[dict, dict]:
    """The result as a JSON record (its fields are numbers, short tuples and a timings dict)."""
    return {}, {"result": asdict(r), "inputs": inputs}


def _from_record(rec) -> ArrayForceResult | None:
    if rec is None:
        return None
    _, meta = rec
    try:
        d = dict(meta["result"])
        names = {f.name for f in fields(ArrayForceResult)}
        if not set(d) <= names:
            return None
        for k in ("F_N_per_bead", "F0_N_per_contact", "flat_radius_um"):
            if k in d and d[k] is not None:
                d[k] = tuple(d[k])
        return ArrayForceResult(**d)
    except (KeyError, TypeError, ValueError):
        return None


def _finite_force(x, name: str) -> None:
    if x is None:
        return
    if not (isinstance(x, (int, float)) and math.isfinite(x) and abs(x) < _F_MAX_N):
        raise ValueError(f"{name} {x!r} is outside the physical range")


def _checked_record(arrays: dict, meta: dict) -> ArrayForceResult:
    """The cached array entry, or a ValueError unless it is physical: finite forces below 1e5 N, finite errors."""
    r = _from_record((arrays, meta))
    if r is None:
        raise ValueError("it is not an array-force record")
    for name in ("F_N", "F0_N", "F_fine_N", "F_coarse_N"):
        _finite_force(getattr(r, name), name)
    for x in tuple(r.F_N_per_bead) + tuple(r.F0_N_per_contact):
        _finite_force(x, "a per-bead force")
    for name in ("F_error_estimate_rel", "F0_error_estimate_rel"):
        e = getattr(r, name)
        if e is not None and not (math.isfinite(e) and e >= 0):
            raise ValueError(f"{name} {e!r} must be finite and >= 0")
    if not r.ndof > 0:
        raise ValueError("ndof must be > 0")
    return r


def _load(cache, key: str) -> ArrayForceResult | None:
    return cache.read(ARRAY_CACHE_KIND, key, _checked_record)


def _entry(D: float, H: float, polarity: str, kw: dict, mesh_folder=None) -> ArrayForceResult:
    """One entry (runs in a worker process); ``mesh_folder``: the cache folder its first mesh is shared through
    (the other polarity of the same magnets reads it), None for none."""
    cache = None if mesh_folder is None else ResultCache(mesh_folder)
    return array_force(D, H, polarity=polarity, mesh_cache=cache, **kw)


def array_force_table(diameters, heights, *, polarities=POLARITIES, beads=5, Br_T=BR_T, recoil_mu=RECOIL_MU,
                      bead_diameter=_BEAD_D, bead_mu_r=None, bead_bh="steel-440C", gap=0.0, level=1.0,
                      workers=None, cache=None, progress=True, scheduler=None,
                      scheduler_timeout_s=10.0) -> ArrayForceTable:
    """F and F0 for every (polarity, diameter, height), each entry :func:`array_force` and cached.

    Parameters
    ----------
    diameters, heights : sequence of float
        The magnet geometries [m]: every pair is an entry (diameters below the bead pitch).
    polarities : sequence of str
        ``"alternating"`` and/or ``"equal"``.
    beads, Br_T, recoil_mu, bead_diameter, bead_mu_r, bead_bh, gap, level
        As :func:`array_force` (SI), the same for every entry.
    workers : int, optional
        Local processes for the entries not cached (default: the CPU count; 1 = in this process).
    cache : ResultCache, optional
        Default: the user's; ``ResultCache(enabled=False)`` computes every entry.
    progress : bool
        A progress bar (tqdm) on stderr.
    scheduler : str, optional
        The address of a Dask distributed cluster to compute the missing entries on (``tcp://host:8786``)
        instead of local processes; ``scheduler_timeout_s`` bounds the connection [s].

    Returns
    -------
    ArrayForceTable

    Raises
    ------
    ValueError
        For any bad input (naming the parameter), before anything is computed.
    """
    refuse_in_a_bootstrapping_worker("array_force_table")
    t0 = time.perf_counter()
    D, H = _sizes("diameters", diameters), _sizes("heights", heights)
    pols = tuple(polarities)
    if not pols or any(p not in POLARITIES for p in pols) or len(set(pols)) != len(pols):
        raise ValueError(f"polarities must be distinct values of {POLARITIES}, got {polarities!r}")
    d = _num("bead_diameter", bead_diameter, "m")
    if D.max() >= d:
        raise ValueError(f"diameters must be below the bead pitch {d * 1e3:g} mm (neighbouring magnets would "
                         f"overlap), got {D.max() * 1e3:g} mm")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer))
                                or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    _sphere_model(bead_mu_r, bead_bh)
    kw = dict(beads=beads, Br_T=float(Br_T), recoil_mu=float(recoil_mu), bead_diameter=float(d),
              bead_mu_r=None if bead_mu_r is None else float(bead_mu_r), bead_bh=bead_bh, gap=float(gap),
              level=float(level))
    cache = cache if cache is not None else ResultCache()
    keys, inputs, calls = _table_keys(D, H, pols, kw)
    if scheduler:  # before any entry is claimed or a progress bar drawn
        from ..._parallel import check_scheduler

        if any(_load(cache, k) is None for k in keys.values()):
            check_scheduler(scheduler, scheduler_timeout_s)
    # every polarity's entries in turn (_table_keys' order): the later ones find the first meshes stored, in a
    # folder of this call's own beside the cache (absolute: a Dask worker may run elsewhere), removed when the
    # table is done (the meshes serve only the polarities computed together; kept, they were ~1 MB per entry
    # that nothing read again); one polarity shares nothing
    shared = None
    entries = CachedEntries(ARRAY_CACHE_KIND, load=_load, record=_record, compute=_entry, desc="array forces")
    try:
        if cache.enabled and cache.problem is None and len(pols) > 1:
            shared = _mesh_folder(cache.folder.parent.resolve())
        calls = [c + (shared,) for c in calls]
        found, n_cached = entries.get(keys, inputs, calls, cache, workers, progress, scheduler, scheduler_timeout_s)
    finally:
        if shared is not None:
            shutil.rmtree(shared, ignore_errors=True)

    def grid(attr):
        a = np.array([[[_nan(getattr(found[(p, Dv, Hv)], attr)) for Hv in H.tolist()] for Dv in D.tolist()]
                      for p in pols], dtype=float)
        a.setflags(write=False)
        return a

    D.setflags(write=False)
    H.setflags(write=False)
    return ArrayForceTable(pols, D, H, beads, grid("F_N"), grid("F_error_estimate_rel"), grid("F0_N"),
                           grid("F0_error_estimate_rel"), time.perf_counter() - t0, n_cached)


_MESH_FOLDER_PREFIX = ".array-meshes-"


def _mesh_folder(root: Path) -> str | None:
    """A new folder in ``root`` for one table's shared meshes, named by this process and host (None if none can
    be made: the entries then mesh alone). Folders this host's processes left and that are gone (killed
    mid-table) are removed."""
    import socket

    host = socket.gethostname().replace("@", "_")
    for old in root.glob(f"{_MESH_FOLDER_PREFIX}*@*@*"):
        try:
            pid, owner, _ = old.name[len(_MESH_FOLDER_PREFIX):].split("@", 2)
            if owner != host:
                continue  # another machine's (a cache shared over a network): its process is not ours to ask
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(old, ignore_errors=True)
        except (ValueError, OSError):  # not ours, or a process we may not signal: left alone
            pass
    try:
        return tempfile.mkdtemp(prefix=f"{_MESH_FOLDER_PREFIX}{os.getpid()}@{host}@", dir=root)
    except OSError:
        return None


def _table_keys(D, H, pols, kw: dict) -> tuple[dict, dict, list]:
    """Cache key, key record and compute arguments of every (polarity, D, H) entry (a repeat is one entry)."""
    keys, inputs, calls = {}, {}, []
    for p in pols:
        for Dv in np.asarray(D, dtype=float).tolist():
            for Hv in np.asarray(H, dtype=float).tolist():
                eid = (p, Dv, Hv)
                if eid in keys:
                    continue
                inputs[eid] = _key_inputs(Dv, Hv, p, kw)
                keys[eid] = result_key(ARRAY_CACHE_KIND, inputs[eid])
                calls.append((Dv, Hv, p, kw))
    return keys, inputs, calls


def array_entries_to_compute(diameters, heights, *, cache, polarities=POLARITIES, beads=5, Br_T=BR_T,
                             recoil_mu=RECOIL_MU, bead_diameter=_BEAD_D, bead_mu_r=None, bead_bh="steel-440C",
                             gap=0.0, level=1.0) -> int:
    """How many distinct entries of the table ``cache`` does not hold (what a size guard must price)."""
    kw = dict(beads=beads, Br_T=float(Br_T), recoil_mu=float(recoil_mu), bead_diameter=float(bead_diameter),
              bead_mu_r=None if bead_mu_r is None else float(bead_mu_r), bead_bh=bead_bh, gap=float(gap),
              level=float(level))
    keys, _, _ = _table_keys(diameters, heights, tuple(polarities), kw)
    return sum(_load(cache, k) is None for k in keys.values())


def _nan(x) -> float:
    return float("nan") if x is None else float(x)
