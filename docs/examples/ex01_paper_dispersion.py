"""Example 1: the paper's chain on a rigid substrate -- gaps, ZGV point, fitted shear stiffness.

Run: python docs/examples/ex01_paper_dispersion.py
"""

import femgran as fg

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
