"""
A magnet's compliance, and a substrate-stiffness table
======================================================

What the bead feels through the magnet: the 4 x 4 compliance at the contact point (u_x, u_y,
u_z, theta_y), static and at a frequency, then a small table of effective substrate
stiffnesses over magnet heights, forces and both shear models, as ``femgran compliance`` and
``femgran table`` compute them. Meshes are coarse (4 mm elements) for speed; about 10 s cold.

Run: ``python docs/examples/ex04_compliance_table.py``
"""

import matplotlib.pyplot as plt
import numpy as np

import femgran as fg
from femgran.coupling.tables import TABLE_COLUMNS, SweepSpec, substrate_table
from femgran.fem.magnet import tall_magnet
from femgran.fem.solution import solve_magnet

# %%
# The compliance of the tall magnet
# ---------------------------------
# :func:`~femgran.fem.solution.solve_magnet` meshes, assembles and solves the magnet; its
# :class:`~femgran.fem.compliance.InterfaceCompliance` sums the modes (mode acceleration) for
# C(f) below half the highest retained mode.
sol = solve_magnet(tall_magnet(mesh_size=4e-3), 10e3)
ic = sol.compliance
np.set_printoptions(precision=3, linewidth=110)
print(f"f_flex1 = {sol.f_flex1_Hz:.0f} Hz, {sol.ndof} DOF; C(f) valid below {ic.valid_below_Hz:.0f} Hz")
print("static compliance (m/N, rad/(N m) for the twist):")
print(ic.matrix)
for f in (0.0, 1000.0, 1870.0, 3000.0):
    d = ic.diagonal(ic.dynamic(f)[0])
    print(f"  {f:6.0f} Hz: lateral {d['lateral_m_per_N']:+.3e} m/N, axial {d['axial_m_per_N']:.3e} m/N")

# %%
# A substrate table
# -----------------
# Three heights of a D = 10 mm magnet, two bead–magnet forces, Hertz–Mindlin and rough (F/λ)
# shear, static and at 1 kHz: one eigen solve per geometry serves every row.
sweep = SweepSpec(diameters=(10e-3,), heights=(10e-3, 20e-3, 42.94e-3), forces=(5.0, 10.0),
                  shear_models=("hertz", "rough"), frequencies=(0.0, 1000.0), setup=fg.paper_setup(),
                  magnet=fg.NDFEB, magnet_fields={"mesh_size": 4e-3})
rows, solutions = substrate_table(sweep, workers=1, progress=False)
col = {c: i for i, c in enumerate(TABLE_COLUMNS)}
print(f"{'H (mm)':>7} {'F (N)':>6} {'shear':>6} {'f (Hz)':>7} {'K_S,eff (N/m)':>14} {'eta2,eff':>9}")
for r in rows:
    print(f"{r[col['H_mm']]:7.2f} {r[col['F_N']]:6.1f} {r[col['shear_model']]:>6} {r[col['f_Hz']]:7.0f} "
          f"{r[col['Kt_S_eff_N_per_m']]:14.3e} {r[col['eta2_eff']]:9.3f}")

# %%
# The static effective shear stiffness against the height: the tall magnet's bending compliance
# softens the Hertz–Mindlin contact several times, the rough contact (already soft) much less.
fig, ax = plt.subplots(figsize=(5.5, 4), layout="constrained")
for model, marker in (("hertz", "o"), ("rough", "s")):
    for F in sweep.forces:
        sel = [r for r in rows if r[col["shear_model"]] == model and r[col["F_N"]] == F and r[col["f_Hz"]] == 0]
        ax.plot([r[col["H_mm"]] for r in sel], [r[col["Kt_S_eff_N_per_m"]] for r in sel], marker=marker,
                label=f"{model}, F = {F:g} N")
ax.set_yscale("log")
ax.set_xlabel("magnet height H (mm), D = 10 mm")
ax.set_ylabel("static K̃_S,eff (N/m)")
ax.legend()
plt.show()
