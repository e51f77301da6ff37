"""Everything femgran shows a person: the Markdown report, its figures, the plots, mode-shape pictures.

Every figure is built here (:mod:`~femgran.report.plots` for panels,
:mod:`~femgran.report.figures` for the report's composites and their renderer,
:mod:`~femgran.report.modeshapes` for 3D mode shapes); matplotlib and pyvista are
imported only when a figure is drawn.
"""

from .figures import FigureRenderer
from .markdown import COUPLED_COLUMNS, DISPERSION_COLUMNS, coupled_rows, dispersion_rows, stiffness_rows, write_report

__all__ = ["FigureRenderer", "write_report", "coupled_rows", "dispersion_rows", "stiffness_rows", "COUPLED_COLUMNS",
           "DISPERSION_COLUMNS"]
