"""
The hypothesis test's map: which magnet would explain the measured edge?
========================================================================

Hypothesis H1 of the paper's study asks whether the magnet's compliance alone can soften the
bead–magnet shear down to the measured 1870 Hz gap edge. The study's map (``femgran run``,
``report.md``) shows, over the magnet's diameter D and height H, the lower gap edge predicted with
Hertz–Mindlin contacts in series with the magnet's static compliance, and the magnet's first
flexural frequency; the magnets the paper could have had lie on the f_flex1 = 3.4 kHz contour,
those giving the measured edge on the red one.

This is the same computation on a 3 x 3 grid with coarse meshes (5 mm elements; the study uses
a finer mesh on a larger grid), drawn with :func:`femgran.report.plots.plot_hypothesis_map`.
The static compliance in series is the map's quick picture only: the verdict uses the dynamic
edge of the coupled cell (the coupled-dispersion example), lower near the magnet's resonance.
About 20 s cold, a second with the result cache warm.

Run: ``python docs/examples/ex08_hypothesis_map.py``
"""

import matplotlib.pyplot as plt
import numpy as np

import femgran as fg
from femgran.coupling import chain_on_magnet
from femgran.fem.magnet import MagnetSpec
from femgran.fem.solution import solve_magnet
from femgran.lattice import substrate_contact
from femgran.report.plots import plot_hypothesis_map

D_mm = np.array([8.0, 10.0, 12.0])
H_mm = np.array([20.0, 35.0, 50.0])
setup = fg.paper_setup()
contact = substrate_contact("hertz", 10.0, setup.radius, setup.bead, fg.NDFEB)  # F = 10 N

f1 = np.empty((D_mm.size, H_mm.size))
edge = np.empty_like(f1)
for i, d in enumerate(D_mm):
    for j, h in enumerate(H_mm):
        sol = solve_magnet(MagnetSpec(diameter=d * 1e-3, height=h * 1e-3, mesh_size=5e-3), 0.0)
        f1[i, j] = sol.f_flex1_Hz
        edge[i, j] = fg.lower_gap_edge_Hz(chain_on_magnet(setup, contact, sol.compliance)[1])
        print(f"D = {d:4.1f} mm, H = {h:4.1f} mm: f_flex1 = {f1[i, j]:7.0f} Hz, "
              f"static Hertz-on-FEM edge {edge[i, j]:6.0f} Hz")

# %%
fig, ax = plt.subplots(figsize=(6.4, 5), layout="constrained")
plot_hypothesis_map(D_mm, H_mm, edge, f1, ax=ax, magnets=[("tall", 10.0, 42.94)])
ax.set_title("H1 on a 3 x 3 grid, coarse meshes")
plt.show()
