"""femgran: finite-element magnets under magneto-granular phononic crystals.

The top-level namespace stays light (numpy/scipy only): gmsh, scikit-fem,
pyvista and matplotlib are imported by the modules that use them.
"""

from importlib.metadata import PackageNotFoundError, version as _version

from .contact import (
    ChainSetup,
    ContactStiffness,
    contact_radius,
    hertz_identical_spheres,
    hertz_sphere_on_flat,
    paper_setup,
    rough_shear_stiffness,
)
from .lattice import (
    Bands,
    BlochCell,
    Body,
    ContactSpring,
    Dispersion,
    analyse_dispersion,
    assemble_cell,
    band_gaps,
    bead_chain_cell,
    find_zgv,
    fit_substrate_shear,
    lower_gap_edge_Hz,
    solve_bands,
)
from .materials import NDFEB, STEEL_440C, Material

try:
    __version__ = _version("femgran")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "Material", "STEEL_440C", "NDFEB",
    "ContactStiffness", "ChainSetup", "paper_setup", "hertz_identical_spheres",
    "hertz_sphere_on_flat", "rough_shear_stiffness", "contact_radius",
    "Body", "ContactSpring", "BlochCell", "Bands", "Dispersion", "assemble_cell",
    "bead_chain_cell", "solve_bands", "analyse_dispersion", "band_gaps", "find_zgv",
    "lower_gap_edge_Hz", "fit_substrate_shear", "__version__",
]
