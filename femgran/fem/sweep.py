"""Substrate-stiffness tables: magnet geometries x static forces x shear models x frequencies.

One eigen solve per geometry serves every force and frequency: the magnet's
static compliance and retained modes are computed once (in a worker process,
or on a Dask cluster), and C(omega) and K_eff are evaluated for all rows.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..contact import ChainSetup, hertz_sphere_on_flat, rough_shear_stiffness
from ..materials import Material
from ..substrate import series_stiffness

__all__ = ["GeometryResult", "geometry_compliance", "SweepSpec", "substrate_table", "TABLE_COLUMNS"]


TABLE_COLUMNS = ["D_mm", "H_mm", "F_N", "shear_model", "f_Hz", "C_lat_m_per_N", "C_ax_m_per_N",
                 "C_tw_rad_per_Nm", "Kt_S_eff_N_per_m", "Kt_N_eff_N_per_m", "Kt_T_eff_Nm", "eta2_eff",
                 "f_flex1_Hz"]


@dataclass(frozen=True)
class GeometryResult:
    """What one magnet geometry contributes to a table (picklable, small)."""

    diameter: float
    height: float
    static: np.ndarray
    static2: np.ndarray
    omega: np.ndarray
    gains: np.ndarray
    f_flex1_Hz: float
    ndof: int
    n_modes: int
    wall_s: float

    def compliance(self):
        """The :class:`~femgran.fem.compliance.InterfaceCompliance` of this geometry."""
        from .compliance import InterfaceCompliance

        return InterfaceCompliance("face", self.static, self.static2, self.omega, self.gains, None,
                                   np.zeros((4, 4)))


def geometry_compliance(diameter: float, height: float, f_max_Hz: float, magnet_fields: dict | None = None,
                        cutoff_factor: float = 2.5) -> GeometryResult:
    """Face compliance of one magnet with modes up to ``cutoff_factor * f_max_Hz`` (at least 4).

    Runs anywhere (a worker process, a Dask worker): it meshes, assembles and solves.
    """
    from .compliance import interface_compliance
    from .magnet import MagnetSpec, build_magnet
    from .modes import classify_modes, solve_modes_up_to

    t0 = time.perf_counter()
    spec = MagnetSpec(diameter=diameter, height=height, **(magnet_fields or {}))
    model, _ = build_magnet(spec)
    cutoff = cutoff_factor * f_max_Hz
    modes = solve_modes_up_to(model, cutoff, classify=False)
    fr, _ = classify_modes(model, modes.shapes)
    bend = np.flatnonzero(fr[:, 0] + fr[:, 1] >= 0.5)
    f1 = float(modes.frequencies[bend[0]]) if bend.size else float("nan")
    if not math.isfinite(f1):
        raise RuntimeError(f"no flexural mode among the first {modes.frequencies.size} of D = {diameter}, H = {height}")
    ic = interface_compliance(model, modes)
    return GeometryResult(diameter, height, ic.static, ic.static2, ic.omega, ic.gains, f1, model.ndof,
                          int(ic.omega.size), time.perf_counter() - t0)


@dataclass(frozen=True)
class SweepSpec:
    """The table's axes and the fixed chain parameters.

    Attributes
    ----------
    diameters, heights : tuple of float
        Magnet geometries [m] (every pair).
    forces : tuple of float
        Bead–magnet static forces F [N].
    shear_models : tuple of str
        ``hertz``, ``rough`` (F / lambda) or ``value`` (``Kt_S_value``).
    frequencies : tuple of float
        [Hz]; 0 = static.
    setup : ChainSetup
        Bead radius, bead–bead K_S (for eta2), and materials via ``bead``/``magnet``.
    magnet : Material
    elastic_length : float
        lambda [m] of the rough model.
    Kt_S_value : float or None
    magnet_fields : dict
        Extra :class:`~femgran.fem.magnet.MagnetSpec` fields (support, resolution, ...).
    """

    diameters: tuple
    heights: tuple
    forces: tuple
    shear_models: tuple
    frequencies: tuple
    setup: ChainSetup
    magnet: Material
    elastic_length: float = 3e-6
    Kt_S_value: float | None = None
    magnet_fields: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("diameters", "heights", "forces", "shear_models", "frequencies"):
            if len(getattr(self, name)) == 0:
                raise ValueError(f"the sweep over {name} is empty")
        for name in ("diameters", "heights", "forces"):
            for v in getattr(self, name):
                if not (math.isfinite(v) and v > 0):
                    raise ValueError(f"every value in {name} must be > 0, got {v!r}")
        for f in self.frequencies:
            if not (math.isfinite(f) and f >= 0):
                raise ValueError(f"frequencies must be >= 0 Hz, got {f!r}")
        for m in self.shear_models:
            if m not in ("hertz", "rough", "value"):
                raise ValueError(f"shear model must be hertz, rough or value, got {m!r}")
        if "value" in self.shear_models and (self.Kt_S_value is None or not self.Kt_S_value >= 0):
            raise ValueError("shear model 'value' needs a Kt_S value >= 0 (--Kt-S-N-per-m)")

    @property
    def geometries(self) -> list:
        return [(D, H) for D in self.diameters for H in self.heights]


def _rows_for(res: GeometryResult, sweep: SweepSpec) -> list:
    ic = res.compliance()
    f = np.asarray(sweep.frequencies, dtype=float)
    C = ic.dynamic(f)
    c_lat, c_ax, c_tw = 0.5 * (C[:, 0, 0] + C[:, 2, 2]), C[:, 1, 1], C[:, 3, 3]
    rows = []
    R = sweep.setup.radius
    for F in sweep.forces:
        contact = hertz_sphere_on_flat(F, R, sweep.setup.bead, sweep.magnet)
        for model in sweep.shear_models:
            kts = {"hertz": contact.shear, "rough": rough_shear_stiffness(F, sweep.elastic_length),
                   "value": sweep.Kt_S_value}[model]
            # vectorised over frequency (series_stiffness takes arrays)
            ks, kn, kt = (series_stiffness(kts, c_lat), series_stiffness(contact.normal, c_ax),
                          series_stiffness(contact.torsion, c_tw))
            for i, fi in enumerate(f.tolist()):
                rows.append([res.diameter * 1e3, res.height * 1e3, F, model, fi, float(c_lat[i]), float(c_ax[i]),
                             float(c_tw[i]), float(ks[i]), float(kn[i]), float(kt[i]),
                             float(ks[i]) / sweep.setup.K_S, res.f_flex1_Hz])
    return rows


def substrate_table(sweep: SweepSpec, *, workers: int | None = None, scheduler: str | None = None,
                    progress: bool = True, scheduler_timeout_s: float = 10.0) -> tuple[list, list]:
    """Compute the table: returns (rows in ``TABLE_COLUMNS`` order, per-geometry results).

    Geometries run on local processes (``workers``, default: the CPU count,
    1 = in this process), or on the Dask distributed cluster at ``scheduler``.

    Raises
    ------
    ValueError
        If the scheduler cannot be reached.
    """
    from tqdm import tqdm

    geoms = sweep.geometries
    f_max = max(max(sweep.frequencies), 1.0)
    args = [(D, H, f_max, sweep.magnet_fields) for D, H in geoms]
    results = {}
    bar = tqdm(total=len(geoms), desc="geometries", disable=not progress, leave=False)
    try:
        if scheduler:
            results = _run_dask(scheduler, args, bar, scheduler_timeout_s)
        elif (workers or 0) == 1 or len(geoms) == 1:
            for a in args:
                results[a[:2]] = geometry_compliance(*a)
                bar.update()
        else:
            import os

            from .._parallel import run_on_processes

            def done(i, res):
                results[args[i][:2]] = res
                bar.update()

            run_on_processes(geometry_compliance, args, min(workers or os.cpu_count() or 1, len(geoms)), done)
    finally:
        bar.close()
    rows = []
    ordered = [results[g] for g in geoms]
    for res in ordered:
        rows += _rows_for(res, sweep)
    return rows, ordered


def _run_dask(address: str, args: list, bar, timeout: float) -> dict:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover
        raise ValueError("--scheduler needs dask.distributed: pip install 'femgran[dask]'") from exc
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from exc
    try:
        futs = [client.submit(geometry_compliance, *a, pure=False) for a in args]
        keys = {f.key: a[:2] for f, a in zip(futs, args)}
        out = {}
        for fu in as_completed(futs):
            out[keys[fu.key]] = fu.result()
            bar.update()
        return out
    finally:
        client.close()
