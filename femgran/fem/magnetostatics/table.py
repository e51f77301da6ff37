"""A table of the bead's pull over magnet geometries (diameters x heights), each entry cached.

Every entry is one :func:`~femgran.fem.magnetostatics.bead_force` call, stored in femgran's result
cache (kind ``"bead-force"``: numbers and a JSON record, no pickles) under the hash of every input
that defines it, so a table that grows by a row computes only the new row. Entries not cached run on
local processes (:func:`femgran._parallel.run_on_processes`), each stored as it arrives: an
interrupted table keeps what it finished. Two runs sharing a cache compute each entry once (the
entry's claim, as the study's FEM jobs).
"""

from __future__ import annotations

import math

import inspect
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from ..._cache import ResultCache, result_key
from ..._parallel import refuse_in_a_bootstrapping_worker, run_on_dask, run_on_processes
from .api import _check_proportions, _num, _sphere_model, bead_force
from .model import BR_T, GAP_RANGE_REL, RATIO_RANGE, RECOIL_MU, _BEAD_D, ForceResult, _Setup  # noqa: F401 (re-exported)

__all__ = ["ForceTable", "force_table", "CachedEntries", "check_table_inputs", "force_key_inputs", "entries_to_compute",
           "entry_cost", "RATIO_RANGE", "GAP_RANGE_REL", "CACHE_KIND", "FORMAT"]

CACHE_KIND = "bead-force"
#: Bump when an entry's meaning changes (the solver, its defaults, the record's layout).
FORMAT = 1
_CONTACT_GAPS = inspect.signature(bead_force).parameters["contact_gaps"].default
_FIELDS = ("F_N", "F_error_estimate_rel", "B_face_center_T", "ndof", "gaps_solved_um", "F_at_gaps_N")


@dataclass(frozen=True)
class ForceTable:
    """F [N] on the bead for every (diameter, height): ``F_N[i, j]`` is ``D_m[i]``, ``H_m[j]``.

    Attributes
    ----------
    D_m, H_m : ndarray
        Magnet diameters and heights [m] (as given).
    F_N, F_error_estimate_rel, B_face_center_T : ndarray, shape (nD, nH)
        :class:`~femgran.fem.magnetostatics.ForceResult`'s fields of each entry.
    ndof : ndarray of int, shape (nD, nH)
        Unknowns of each entry's finest solve.
    method : str
        What was solved (the same for every entry).
    wall_s : float
        Wall time of the whole table [s] (cache reads included).
    n_cached : int
        Distinct entries read from the cache, not computed by this call (a repeated size is one entry).
    """

    D_m: np.ndarray
    H_m: np.ndarray
    F_N: np.ndarray
    F_error_estimate_rel: np.ndarray
    B_face_center_T: np.ndarray
    wall_s: float
    n_cached: int
    ndof: np.ndarray | None = None
    method: str = ""

    @property
    def shape(self) -> tuple[int, int]:
        """(number of diameters, number of heights) of the grid."""
        return (self.D_m.size, self.H_m.size)


def _sizes(name: str, values) -> np.ndarray:
    try:
        x = np.atleast_1d(np.array(values, dtype=float))  # a copy: the table's is frozen
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers [m], got {values!r}") from None
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D sequence [m], got shape {x.shape}")
    for v in x:
        _num(name, v, "m")
    return x


def check_table_inputs(diameters, heights, *, Br_T=BR_T, recoil_mu=RECOIL_MU, bead_diameter=_BEAD_D,
                       bead_mu_r=None, bead_bh="steel-440C", gap=0.0, level=1.0) -> tuple[np.ndarray, np.ndarray]:
    """Validate a table's inputs as :func:`bead_force` would, for every entry, before any work.

    Returns the diameters and heights as float arrays; raises a ValueError naming the parameter.
    """
    D, H = _sizes("diameters", diameters), _sizes("heights", heights)
    sphere = _sphere_model(bead_mu_r, bead_bh)
    Br, mu = _num("Br_T", Br_T, "T", high=10.0), _num("recoil_mu", recoil_mu, "1", 1.0, strict=False)
    a, lv = 0.5 * _num("bead_diameter", bead_diameter, "m"), _num("level", level, "1")
    g = _num("gap", gap, "m", strict=False)
    gaps = (g,) if g > 0 else _CONTACT_GAPS
    for d in D:
        for h in H:
            _check_proportions(_Setup(R=0.5 * d, H=h, Br=Br, mu_rec=mu, a=a, sphere=sphere, level=lv), gaps,
                               "gap" if g > 0 else "contact_gaps")
    return D, H


def force_key_inputs(diameter, height, *, Br_T, recoil_mu, bead_diameter, bead_mu_r, bead_bh, gap, level) -> dict:
    """The record whose hash names an entry: every input that defines F (validated values, SI)."""
    if bead_mu_r is not None:
        sphere = {"mu_r": float(bead_mu_r)}
    else:  # the curve's parameters, not its name: a name whose parameters change is a new entry
        c = _sphere_model(None, bead_bh)
        sphere = {"Js_T": float(c.Js_T), "mu_i": float(c.mu_i)}
    g = float(gap)
    return {"format": FORMAT, "diameter_m": float(diameter), "height_m": float(height), "Br_T": float(Br_T),
            "recoil_mu": float(recoil_mu), "bead_diameter_m": float(bead_diameter), "sphere": sphere, "gap_m": g,
            "contact_gaps_m": None if g > 0 else [float(x) for x in _CONTACT_GAPS], "level": float(level)}


def _keys(D, H, kw: dict) -> tuple[dict, dict]:
    """Cache key and key record of every (D, H) pair (a repeated size is one entry)."""
    keys, inputs = {}, {}
    for d in np.asarray(D, dtype=float).tolist():
        for h in np.asarray(H, dtype=float).tolist():
            inputs[(d, h)] = force_key_inputs(d, h, **kw)
            keys[(d, h)] = result_key(CACHE_KIND, inputs[(d, h)])
    return keys, inputs


def entries_to_compute(diameters, heights, *, cache, Br_T=BR_T, recoil_mu=RECOIL_MU, bead_diameter=_BEAD_D,
                       bead_mu_r=None, bead_bh="steel-440C", gap=0.0, level=1.0) -> int:
    """How many distinct entries of the table ``cache`` does not hold (what a size guard must price)."""
    kw = dict(Br_T=Br_T, recoil_mu=recoil_mu, bead_diameter=bead_diameter, bead_mu_r=bead_mu_r, bead_bh=bead_bh,
              gap=gap, level=level)
    keys, _ = _keys(diameters, heights, kw)
    return sum(_load(cache, k) is None for k in set(keys.values()))


def entry_cost(level: float, gap: float = 0.0) -> tuple[float, float]:
    """Rough (seconds, bytes) of one entry on one core: measured 11 s and 170 MB at level 1 and contact
    (tall magnet, saturating bead, 15k unknowns; 37 s, 320 MB at level 0.5), unknowns as level^-2.
    A gap > 0 solves one gap instead of three."""
    n = 2e4 / level**2  # unknowns of the finest solve, with a margin for slender shapes
    return (1.0 if gap > 0 else 3.0) * (0.7 + 2.5 * n / 1.5e4), 1.2e8 + 4e3 * n


def _record(r: ForceResult, inputs: dict) -> tuple[dict, dict]:
    arrays = {k: np.asarray(getattr(r, k), dtype=int if k == "ndof" else float) for k in _FIELDS}
    return arrays, {"method": r.method, "gap_um": r.gap_um, "timings_s": r.timings_s, "inputs": inputs}


def _checked_record(arrays: dict, meta: dict) -> ForceResult:
    """The cached force entry, or a ValueError unless it is physical: a finite pull below 1e5 N, a finite error."""
    r = _from_record((arrays, meta))
    if r is None:
        raise ValueError("it is not a force record")
    if not (math.isfinite(r.F_N) and abs(r.F_N) < 1e5 and math.isfinite(r.F_error_estimate_rel)
            and r.F_error_estimate_rel >= 0 and r.ndof > 0 and math.isfinite(r.B_face_center_T)
            and abs(r.B_face_center_T) < 100):
        raise ValueError(f"F_N {r.F_N!r} or its error or field is outside the physical range")
    return r


def _load(cache, key: str) -> ForceResult | None:
    """The cached force entry (checked: :func:`_checked_record`), or None."""
    return cache.read(CACHE_KIND, key, _checked_record)


def _from_record(rec) -> ForceResult | None:
    """The cached result, or None when the record is incomplete (then it is computed again)."""
    if rec is None:
        return None
    arrays, meta = rec
    try:
        return ForceResult(F_N=float(arrays["F_N"]), F_error_estimate_rel=float(arrays["F_error_estimate_rel"]),
                           gap_um=float(meta["gap_um"]), B_face_center_T=float(arrays["B_face_center_T"]),
                           method=str(meta["method"]), ndof=int(arrays["ndof"]), timings_s=dict(meta["timings_s"]),
                           gaps_solved_um=tuple(arrays["gaps_solved_um"].tolist()),
                           F_at_gaps_N=tuple(arrays["F_at_gaps_N"].tolist()))
    except (KeyError, TypeError, ValueError):
        return None


def _entry(diameter: float, height: float, kw: dict) -> ForceResult:
    """One entry (runs in a worker process): bead_force without its field."""
    return bead_force(diameter, height, **kw)


def force_table(diameters, heights, *, Br_T=BR_T, recoil_mu=RECOIL_MU, bead_diameter=_BEAD_D, bead_mu_r=None,
                bead_bh="steel-440C", gap=0.0, level=1.0, workers=None, cache=None, progress=True) -> ForceTable:
    """F on the bead for every (diameter, height) pair, each entry :func:`bead_force` and cached.

    Parameters
    ----------
    diameters, heights : sequence of float
        The magnet geometries [m]: every pair is an entry.
    Br_T, recoil_mu, bead_diameter, bead_mu_r, bead_bh, gap, level
        As :func:`bead_force` (SI), the same for every entry.
    workers : int, optional
        Local processes for the entries not cached (default: the CPU count; 1 = in this process). They
        are spawned: a script calling this with workers > 1 needs ``if __name__ == "__main__":``.
    cache : ResultCache, optional
        Default: the user's (:func:`femgran._cache.cache_dir`); ``ResultCache(enabled=False)`` computes all.
    progress : bool
        A progress bar (tqdm) on stderr.

    Returns
    -------
    ForceTable

    Raises
    ------
    ValueError
        For any bad input (naming the parameter), before anything is computed.
    """
    refuse_in_a_bootstrapping_worker("force_table")
    t0 = time.perf_counter()
    D, H = check_table_inputs(diameters, heights, Br_T=Br_T, recoil_mu=recoil_mu, bead_diameter=bead_diameter,
                              bead_mu_r=bead_mu_r, bead_bh=bead_bh, gap=gap, level=level)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, (int, np.integer))
                                or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    cache = cache if cache is not None else ResultCache()
    if cache.problem and progress:
        print(f"femgran: {cache.problem}", file=sys.stderr)
    kw = dict(Br_T=float(Br_T), recoil_mu=float(recoil_mu), bead_diameter=float(bead_diameter),
              bead_mu_r=None if bead_mu_r is None else float(bead_mu_r), bead_bh=bead_bh, gap=float(gap),
              level=float(level))
    keys, inputs = _keys(D, H, kw)
    entries = CachedEntries(CACHE_KIND, load=_load, record=_record, compute=_entry,
                            desc="bead forces")
    found, n_cached = entries.get(keys, inputs, [(d, h, kw) for d, h in keys], cache, workers, progress)
    grid = [[found[(d, h)] for h in H.tolist()] for d in D.tolist()]
    field = lambda k, dtype=float: _frozen(np.array([[getattr(r, k) for r in row] for row in grid], dtype=dtype))
    return ForceTable(D_m=_frozen(D), H_m=_frozen(H), F_N=field("F_N"),
                      F_error_estimate_rel=field("F_error_estimate_rel"), B_face_center_T=field("B_face_center_T"),
                      wall_s=time.perf_counter() - t0, n_cached=n_cached, ndof=field("ndof", int),
                      method=grid[0][0].method)


@dataclass(frozen=True, eq=False)
class CachedEntries:
    """How a table's entries are read from and written to the result cache, and computed when missing.

    One home for the loop every cached magnetostatic table shares (the single bead's and the
    array's): entries found in the cache are used; the others are claimed (two runs sharing a cache
    compute each entry once), computed on local processes and stored as each arrives (an interrupted
    table keeps what it finished); an entry another run holds is waited for and read back.

    Attributes
    ----------
    kind : str
        The cache kind of the entries.
    load : callable
        ``load(cache, key) -> result or None`` (checked on read).
    record : callable
        ``record(result, inputs) -> (arrays, meta)`` for the cache.
    compute : callable
        ``compute(*args) -> result``; picklable (it runs in spawned workers).
    desc : str
        The progress bar's label.
    """

    kind: str
    load: object
    record: object
    compute: object
    desc: str = "entries"

    def get(self, keys: dict, inputs: dict, calls: list, cache, workers, progress: bool,
            scheduler: str | None = None, scheduler_timeout_s: float = 10.0) -> tuple[dict, int]:
        """({entry id: result} for every id of ``keys``, how many came from the cache).

        ``keys``: entry id -> cache key (ids in table order; a repeated key is one entry);
        ``inputs``: entry id -> the key's record (stored beside the result); ``calls``: the
        ``compute`` arguments of each id, in the order of ``keys``. ``scheduler``: the address of a
        Dask distributed cluster to compute on instead of local processes.
        """
        from tqdm import tqdm

        refuse_in_a_bootstrapping_worker(f"the {self.desc} table")
        args = dict(zip(keys, calls))
        found, todo = {}, []
        for eid in keys:
            r = self.load(cache, keys[eid])
            if r is not None:
                found[eid] = r
            else:
                todo.append(eid)
        n_cached = len(found)
        bar = tqdm(total=len(keys), initial=n_cached, desc=self.desc, disable=not progress, leave=False)
        claims = {}
        try:
            mine, theirs = [], []
            for eid in todo:
                c = cache.claim(self.kind, keys[eid])
                if c is None:  # another run is computing it
                    theirs.append(eid)
                    continue
                r = self.load(cache, keys[eid])  # finished by another run meanwhile
                if r is not None:
                    found[eid] = r
                    n_cached += 1
                    c.release()
                    bar.update()
                else:
                    mine.append(eid)
                    claims[eid] = c
            run = (workers, scheduler, scheduler_timeout_s)
            self._compute(mine, args, keys, inputs, cache, claims, found, run, bar)
            late = []
            for eid in theirs:  # wait for the other run's entry, then read it (compute it if that run died)
                c = cache.claim(self.kind, keys[eid], wait=True)
                r = self.load(cache, keys[eid])
                if r is None:
                    late.append(eid)
                    claims[eid] = c
                else:
                    found[eid] = r
                    n_cached += 1
                    c.release()
                    bar.update()
            self._compute(late, args, keys, inputs, cache, claims, found, run, bar)
        finally:
            bar.close()
            for c in claims.values():
                c.release()
        return found, n_cached

    def _compute(self, jobs: list, args: dict, keys: dict, inputs: dict, cache, claims: dict, found: dict,
                 run: tuple, bar) -> None:
        """Compute ``jobs`` (entry ids), storing each (and releasing its claim) as it finishes.

        ``run``: (local workers, Dask scheduler address or None, its connection timeout [s]).
        """
        if not jobs:
            return

        def done(i, r):
            eid = jobs[i]
            found[eid] = r
            cache.store(self.kind, keys[eid], *self.record(r, inputs[eid]))
            claims.pop(eid).release()
            bar.update()

        workers, scheduler, timeout_s = run
        calls = [args[e] for e in jobs]
        if scheduler:
            run_on_dask(self.compute, calls, scheduler, done, timeout_s)
            return
        n = min(workers or os.cpu_count() or 1, len(jobs))
        run_on_processes(self.compute, calls, n, done, names=[f"{self.desc} entry {e}" for e in jobs])


def _frozen(x: np.ndarray) -> np.ndarray:
    x.setflags(write=False)
    return x
