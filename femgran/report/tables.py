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
        k_pi, f = bp.k_pi_over_a.tolist(), bp.frequencies  # a property: computed once, not per row
        for j in range(f.shape[1]):
            fj, pj = f[:, j].tolist(), pp[:, j].tolist()
            rows += [(p, j, k_pi[i], fj[i], pj[i]) for i in range(len(k_pi))]
    return rows


def dispersion_rows(disp, planes) -> list:
    """Rows (``DISPERSION_COLUMNS``) of a dispersion: per plane and band, k, f, group velocity, dominant DOF."""
    rows = []
    for p in planes:
        bp = disp.bands.in_plane(p)
        dom = bp.dominant_dof()
        # the band arrays are properties: taken once per plane (per row they made nk = 1e5 quadratic, 3 min)
        k_pi, k, f, vg = bp.k_pi_over_a.tolist(), bp.k.tolist(), bp.frequencies, bp.group_velocity
        names = [label.split(":")[-1] for label in bp.dof_labels]
        for j in range(f.shape[1]):
            fj, vj, dj = f[:, j].tolist(), vg[:, j].tolist(), dom[:, j].tolist()
            rows += [(p, j, k_pi[i], k[i], fj[i], vj[i], names[dj[i]]) for i in range(len(k))]
    return rows


def stiffness_rows(setup) -> list:
    """(quantity, value, unit) rows of a chain's stiffnesses and ratios (``stiffness.csv``)."""
    return [(k, float(v), STIFFNESS_UNITS.get(k, "1")) for k, v in setup.as_dict().items()]
