"""Everything femgran shows a person: the Markdown report, its figures, the plots, mode-shape pictures.

Every figure is built here (:mod:`~femgran.report.plots` for panels,
:mod:`~femgran.report.figures` for the report's composites and their renderer,
:mod:`~femgran.report.modeshapes` for 3D mode shapes); matplotlib and pyvista are
imported only when a figure is drawn.
"""

from .._lazy import attach

# imported when first used (femgran._lazy): a table-only command does not import the study
__getattr__, __dir__, _names = attach(__name__, {
    ".figures": ["FigureRenderer"],
    ".markdown": ["write_report"],
    ".tables": ["COUPLED_COLUMNS", "DISPERSION_COLUMNS", "coupled_rows", "dispersion_rows", "stiffness_rows"],
})
__all__ = ["FigureRenderer", "write_report", "coupled_rows", "dispersion_rows", "stiffness_rows", "COUPLED_COLUMNS",
           "DISPERSION_COLUMNS"]
