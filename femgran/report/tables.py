"""The rows of femgran's CSV tables (dispersion, coupled dispersion, stiffnesses) and their columns.

Pure functions of the typed results, importing nothing heavy: the commands that only write a table
(``femgran stiffness``, ``femgran dispersion``) use them without the report's machinery.
"""

from __future__ import annotations

__all__ = ["coupled_rows", "dispersion_rows", "stiffness_rows", "COUPLED_COLUMNS", "DISPERSION_COLUMNS",
           "STIFFNESS_UNITS"]

#: Columns of a coupled-dispersion table.
COUPLED_COLUMNS = ["plane", "band", "k_pi_over_a", "f_Hz", "magnet_participation"]
#: Columns of a dispersion table.
DISPERSION_COLUMNS = ["plane", "band", "k_pi_over_a", "k_rad_per_m", "f_Hz", "group_velocity_m_per_s",
                      "dominant_dof"]
#: Units of ``ChainSetup.as_dict()`` entries (1 where dimensionless).
STIFFNESS_UNITS = {"K_N": "N/m", "K_S": "N/m", "K_T": "N m", "Kt_N": "N/m", "Kt_S": "N/m", "Kt_T": "N m",
                   "f0_Hz": "Hz", "mass_kg": "kg"}


def coupled_rows(disp, participation, planes) -> list:
    """Rows (plane, band, k in pi/a, f [Hz], magnet participation) of a coupled dispersion."""
    rows = []
    for p in planes:
        bp = disp.bands.in_plane(p)
        pp = participation[:, disp.bands.plane_columns(p)]
        for j in range(bp.frequencies.shape[1]):
            for i in range(bp.k.size):
                rows.append((p, j, float(bp.k_pi_over_a[i]), float(bp.frequencies[i, j]), float(pp[i, j])))
    return rows


def dispersion_rows(disp, planes) -> list:
    """Rows (``DISPERSION_COLUMNS``) of a dispersion: per plane and band, k, f, group velocity, dominant DOF."""
    rows = []
    for p in planes:
        bp = disp.bands.in_plane(p)
        dom = bp.dominant_dof()
        for j in range(bp.frequencies.shape[1]):
            for i in range(bp.k.size):
                rows.append((p, j, float(bp.k_pi_over_a[i]), float(bp.k[i]), float(bp.frequencies[i, j]),
                             float(bp.group_velocity[i, j]), bp.dof_labels[dom[i, j]].split(":")[-1]))
    return rows


def stiffness_rows(setup) -> list:
    """(quantity, value, unit) rows of a chain's stiffnesses and ratios (``stiffness.csv``)."""
    return [(k, float(v), STIFFNESS_UNITS.get(k, "1")) for k, v in setup.as_dict().items()]
