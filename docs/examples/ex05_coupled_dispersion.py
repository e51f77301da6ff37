"""
The chain on finite-element magnets: a coupled dispersion
=========================================================

Each bead sits on a magnet that bends: the Bloch cell is the bead plus the magnet reduced to its
modes (:func:`femgran.coupling.coupled_cell`), as ``femgran coupled`` computes it. The bands are
coloured by the magnet's share of the kinetic energy; the lower sagittal gap edge moves from the
rigid-substrate one, and where it goes is what the dynamic magnet compliance predicts (the
static series compliance of the previous examples is only a diagnostic). Coarse mesh; about
10 s cold.

Run: ``python docs/examples/ex05_coupled_dispersion.py``
"""

import matplotlib.pyplot as plt

import femgran as fg
from femgran.coupling import coupled_cell, magnet_participation
from femgran.fem.magnet import tall_magnet
from femgran.fem.solution import solve_magnet
from femgran.report.plots import plot_dispersion, plot_participation

setup = fg.paper_setup()  # Hertz–Mindlin contacts
rigid = fg.analyse_dispersion(fg.bead_chain_cell(setup), planes=["sagittal"])

# the magnet reduced to its modes up to 25 kHz (2.5 x the top of the bands shown)
sol = solve_magnet(tall_magnet(mesh_size=3e-3), 25e3, reduce_cutoff_Hz=25e3)
red = sol.reduced
print(f"magnet: f_flex1 = {sol.f_flex1_Hz:.0f} Hz, {red.n_modes} modes kept, {sol.ndof} DOF")

coupled = fg.analyse_dispersion(coupled_cell(setup, red), nk=61, planes=["sagittal"])
part = magnet_participation(coupled.bands)
print("rigid substrate, sagittal gaps (Hz):", ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in rigid.gaps["sagittal"]))
print("on the FEM magnet, sagittal gaps (Hz):",
      ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in coupled.gaps["sagittal"]))

# %%
fig, axes = plt.subplots(1, 2, figsize=(9, 5), layout="constrained", sharey=True)
plot_dispersion(rigid, "sagittal", ax=axes[0])
axes[0].set_title("rigid substrate (Hertz)")
plot_participation(coupled, "sagittal", part, ax=axes[1], f_magnet_Hz=sol.f_flex1_Hz, f_max_Hz=12e3)
axes[1].set_title("on the FEM magnet (Hertz)")
axes[0].set_ylim(0, 12)
plt.show()
