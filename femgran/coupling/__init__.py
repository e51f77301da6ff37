"""Where a contact meets a magnet: the one home of the FEM–lattice join.

* :mod:`~femgran.coupling.substrate`: the contact in series with a magnet's
  compliance — static, dynamic C(f), or through a reduced magnet.
* :mod:`~femgran.coupling.cells`: the Bloch cell of a bead on a reduced magnet.
* :mod:`~femgran.coupling.tables`: substrate-stiffness tables over geometry,
  force, shear model and frequency.

Depends on :mod:`femgran.lattice` and :mod:`femgran.fem`; neither of them imports it.
"""

from .cells import CoupledCellParts, coupled_cell, coupled_cell_parts, craig_bampton_cell, magnet_participation
from .substrate import (
    EffectiveSubstrate,
    axisymmetric_compliance,
    chain_on_magnet,
    dynamic_substrate,
    effective_setup,
    effective_substrate_stiffness,
    reduced_substrate,
    self_consistent_edge_Hz,
    series_stiffness,
    series_substrate,
)

__all__ = [
    "CoupledCellParts", "coupled_cell", "coupled_cell_parts", "craig_bampton_cell", "magnet_participation",
    "EffectiveSubstrate", "axisymmetric_compliance", "chain_on_magnet", "dynamic_substrate",
    "effective_setup", "effective_substrate_stiffness", "reduced_substrate", "series_stiffness",
    "series_substrate", "self_consistent_edge_Hz",
]
