"""
The paper's dispersion on a rigid substrate
===========================================

The paper's chain (F0 = 4 N, F = 10 N, 15.875 mm steel 440C beads on NdFeB magnets) on a rigid
substrate: the Hertzian lower gap edge, the bead–substrate shear stiffness K̃_S fitted to the
measured 1870 Hz edge, the band gaps and the zero-group-velocity (ZGV) point with it, and the
bands of both planes. No finite elements: this runs in about a second.

Run: ``python docs/examples/ex01_paper_dispersion.py``
"""

import matplotlib.pyplot as plt

import femgran as fg
from femgran.report.plots import plot_dispersion

hertz = fg.paper_setup()  # F0 = 4 N, F = 10 N, 15.875 mm steel 440C beads on NdFeB
print(f"Hertzian substrate shear stiffness {hertz.Kt_S:.3g} N/m, eta2 = {hertz.eta2:.2f}")
print(f"lower sagittal gap edge with it: {fg.lower_gap_edge_Hz(hertz):.0f} Hz (paper: 3880 Hz)")

kts = fg.fit_substrate_shear(1870.0, hertz)  # the measured gap edge
print(f"K̃_S fitted to 1870 Hz: {kts:.3g} N/m (paper: 2.36e6 N/m)")

disp = fg.analyse_dispersion(fg.bead_chain_cell(hertz.with_substrate(Kt_S=kts)))
gaps = disp.gaps["sagittal"]
zgv = disp.zgv["sagittal"][0]
print("sagittal gaps (Hz):", ", ".join(f"[{lo:.0f}, {hi:.0f}]" for lo, hi in gaps))
print(f"ZGV point: k = {zgv.k_pi_over_a:.3f} pi/a, f = {zgv.f_Hz:.0f} Hz (paper: 0.38 pi/a, 4570 Hz)")

# %%
# The bands of both planes, coloured by the dominant motion, gaps shaded, the ZGV point circled
# (:func:`femgran.report.plots.plot_dispersion`).
fig, axes = plt.subplots(1, 2, figsize=(8, 5), layout="constrained")
for ax, plane in zip(axes, ("sagittal", "horizontal")):
    plot_dispersion(disp, plane, ax=ax)
fig.suptitle(f"rigid substrate, K̃_S = {kts:.3g} N/m")
plt.show()
