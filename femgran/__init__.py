"""femgran: finite-element magnets under magneto-granular phononic crystals.

The top-level namespace stays light (numpy/scipy only): gmsh, scikit-fem,
pyvista and matplotlib are imported by the modules that use them.

Layers (``docs/architecture.md``), each depending only on those below it:
:mod:`femgran.cli` > :mod:`femgran.report` > :mod:`femgran.study` >
:mod:`femgran.coupling` > :mod:`femgran.lattice` | :mod:`femgran.fem` >
the base (:mod:`femgran.materials`, :mod:`femgran.paper`, :mod:`femgran.errors`).
"""

from ._lazy import attach
from .errors import ComputationError, UnstableCellError
from ._version import __version__
from .materials import NDFEB, STEEL_440C, Material

# names are imported from their modules when first used (femgran._lazy): a command that needs one
# contact law does not import SciPy's optimisers or scikit-fem
__getattr__, __dir__, _names = attach(__name__, {
    '.lattice': ['Bands', 'BlochCell', 'Body', 'ChainSetup', 'ContactSpring', 'ContactStiffness', 'Dispersion',
        'SubstrateStiffness', 'analyse_dispersion', 'assemble_cell', 'band_gaps', 'bead_chain_cell',
        'complex_bands', 'contact_radius', 'find_zgv', 'finite_chain_spectrum', 'fit_substrate_shear',
        'hertz_identical_spheres', 'hertz_sphere_on_flat', 'lower_gap_edge_Hz', 'paper_setup',
        'rough_shear_stiffness', 'solve_bands'],
})
__all__ = ['Material', 'STEEL_440C', 'NDFEB', 'ComputationError', 'UnstableCellError', 'ContactStiffness', 'ChainSetup',
    'paper_setup', 'hertz_identical_spheres', 'hertz_sphere_on_flat', 'rough_shear_stiffness', 'contact_radius',
    'Body', 'ContactSpring', 'BlochCell', 'SubstrateStiffness', 'Bands', 'Dispersion', 'assemble_cell',
    'bead_chain_cell', 'solve_bands', 'analyse_dispersion', 'band_gaps', 'find_zgv', 'lower_gap_edge_Hz',
    'fit_substrate_shear', 'complex_bands', 'finite_chain_spectrum', '__version__']
