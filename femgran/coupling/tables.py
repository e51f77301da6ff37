"""Substrate-stiffness tables: magnet geometries x static forces x shear models x frequencies.

One eigen solve per geometry serves every force and frequency: the magnet is
solved once (:func:`femgran.fem.solution.solve_magnet`, in a worker process or on
a Dask cluster), and C(omega) and K_eff are evaluated for all rows.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from .._parallel import refuse_in_a_bootstrapping_worker, run_on_dask, run_on_processes
from ..fem.magnet import MagnetSpec
from ..fem.solution import MagnetSolution, solve_magnet
from ..lattice import SHEAR_MODELS, ChainSetup, substrate_contact
from ..materials import Material
from .substrate import axisymmetric_compliance, series_stiffness

__all__ = ["SweepSpec", "substrate_table", "table_rows", "solve_geometry", "TABLE_COLUMNS", "TABLE_UNITS"]


TABLE_COLUMNS = ["D_mm", "H_mm", "F_N", "shear_model", "f_Hz", "C_lat_m_per_N", "C_ax_m_per_N",
                 "C_tw_rad_per_Nm", "Kt_S_eff_N_per_m", "Kt_N_eff_N_per_m", "Kt_T_eff_Nm", "eta2_eff",
                 "f_flex1_Hz"]
#: The unit of each column (written in the table's JSON sidecar).
TABLE_UNITS = {"D_mm": "mm", "H_mm": "mm", "F_N": "N", "shear_model": "", "f_Hz": "Hz",
               "C_lat_m_per_N": "m/N", "C_ax_m_per_N": "m/N", "C_tw_rad_per_Nm": "rad/(N m)",
               "Kt_S_eff_N_per_m": "N/m", "Kt_N_eff_N_per_m": "N/m", "Kt_T_eff_Nm": "N m/rad", "eta2_eff": "1",
               "f_flex1_Hz": "Hz"}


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
            if m not in SHEAR_MODELS:
                raise ValueError(f"shear model must be one of {', '.join(SHEAR_MODELS)}, got {m!r}")
        if "value" in self.shear_models and (self.Kt_S_value is None or not self.Kt_S_value >= 0):
            raise ValueError("shear model 'value' needs a Kt_S value >= 0 (--Kt-S-N-per-m)")

    @property
    def geometries(self) -> list:
        """Every (D, H) pair of the sweep [m], diameters outer."""
        return [(D, H) for D in self.diameters for H in self.heights]


def solve_geometry(diameter: float, height: float, f_max_Hz: float, magnet_fields: dict | None = None,
                   cutoff_factor: float = 2.5) -> MagnetSolution:
    """One table geometry solved with modes up to ``cutoff_factor * f_max_Hz`` (at least 4).

    Runs anywhere (a worker process, a Dask worker): it meshes, assembles and solves.
    """
    spec = MagnetSpec(diameter=diameter, height=height, **(magnet_fields or {}))
    return solve_magnet(spec, cutoff_factor * f_max_Hz, reduce=False)


def table_rows(sol: MagnetSolution, sweep: SweepSpec) -> list:
    """The rows (``TABLE_COLUMNS`` order) of one solved geometry: every force, shear model and frequency."""
    f = np.asarray(sweep.frequencies, dtype=float)
    c_lat, c_ax, c_tw = axisymmetric_compliance(sol.compliance.dynamic(f))
    rows = []
    R = sweep.setup.radius
    for F in sweep.forces:
        for model in sweep.shear_models:
            c = substrate_contact(model, F, R, sweep.setup.bead, sweep.magnet, elastic_length=sweep.elastic_length,
                                  value=sweep.Kt_S_value)
            # vectorised over frequency (series_stiffness takes arrays)
            ks, kn, kt = (series_stiffness(c.shear, c_lat), series_stiffness(c.normal, c_ax),
                          series_stiffness(c.torsion, c_tw))
            for i, fi in enumerate(f.tolist()):
                rows.append([sol.spec.diameter * 1e3, sol.spec.height * 1e3, F, model, fi, float(c_lat[i]),
                             float(c_ax[i]), float(c_tw[i]), float(ks[i]), float(kn[i]), float(kt[i]),
                             float(ks[i]) / sweep.setup.K_S, sol.f_flex1_Hz])
    return rows


def substrate_table(sweep: SweepSpec, *, workers: int | None = None, scheduler: str | None = None,
                    progress: bool = True, scheduler_timeout_s: float = 10.0) -> tuple[list, list]:
    """Compute the table: returns (rows in ``TABLE_COLUMNS`` order, per-geometry solutions).

    Geometries run on local processes (``workers``, default: the CPU count,
    1 = in this process), or on the Dask distributed cluster at ``scheduler``.

    Raises
    ------
    ValueError
        If the scheduler cannot be reached.
    """
    from tqdm import tqdm

    refuse_in_a_bootstrapping_worker("substrate_table")
    geoms = sweep.geometries
    f_max = max(max(sweep.frequencies), 1.0)
    args = [(D, H, f_max, sweep.magnet_fields) for D, H in geoms]
    results = {}
    bar = tqdm(total=len(geoms), desc="geometries", disable=not progress, leave=False)
    try:
        def done(i, res):
            results[args[i][:2]] = res
            bar.update()

        if scheduler:
            run_on_dask(solve_geometry, args, scheduler, done, scheduler_timeout_s)
        else:
            run_on_processes(solve_geometry, args, min(workers or os.cpu_count() or 1, len(geoms)), done)
    finally:
        bar.close()
    ordered = [results[g] for g in geoms]
    rows = [r for sol in ordered for r in table_rows(sol, sweep)]
    return rows, ordered
