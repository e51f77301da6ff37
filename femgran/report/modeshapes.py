"""Mode shapes drawn off-screen with pyvista (a deformed body coloured by |u|), written as PNG."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from .._io import atomic_write_bytes
from ..fem.elasticity import ElasticModel

__all__ = ["render_mode_png"]


def render_mode_png(model: ElasticModel, shape: np.ndarray, path, *, title: str = "",
                    scale: float | None = None, window_size=(500, 700)) -> Path:
    """Render the deformed body coloured by displacement magnitude to a PNG, off-screen.

    ``scale`` multiplies the displacement (default: largest displacement = 15 % of the body size).
    """
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")  # headless: no X
    import pyvista as pv

    pv.OFF_SCREEN = True
    mesh = model.mesh
    u = model.nodal_displacement(shape)
    umax = np.abs(u).max() or 1.0
    size = np.ptp(mesh.points, axis=0).max()
    s = scale if scale is not None else 0.15 * size / umax
    celltype = pv.CellType.QUADRATIC_TETRA if mesh.order == 2 else pv.CellType.TETRA
    npc = mesh.tets.shape[1]
    cells = np.hstack([np.full((mesh.tets.shape[0], 1), npc), mesh.tets]).ravel()
    grid = pv.UnstructuredGrid(cells, np.full(mesh.tets.shape[0], celltype), mesh.points + s * u)
    grid.point_data["|u|"] = np.linalg.norm(u, axis=1) / umax
    pl = pv.Plotter(off_screen=True, window_size=list(window_size))
    pl.set_background("white")
    pl.add_mesh(grid.extract_surface(nonlinear_subdivision=2, algorithm="dataset_surface"), scalars="|u|", cmap="viridis",
                show_edges=False, scalar_bar_args={"title": "|u| / max", "color": "black"})
    pl.add_mesh(pv.UnstructuredGrid(cells, np.full(mesh.tets.shape[0], celltype), mesh.points)
                .extract_feature_edges(), color="grey", opacity=0.4)
    if title:
        pl.add_text(title, font_size=10, color="black")
    pl.camera_position = "iso"
    pl.camera.up = (0.0, 1.0, 0.0)
    pl.reset_camera()
    img = pl.screenshot(return_img=True)
    pl.close()
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    return atomic_write_bytes(path, buf.getvalue())
