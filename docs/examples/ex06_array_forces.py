"""
The forces of a magnet array
============================

The pull of the magnets on the beads: first one bead on one magnet (axisymmetric nonlinear
magnetostatic FEM, :func:`femgran.fem.magnetostatics.bead_force`, as ``femgran force``), then
two beads on two magnets of alternating polarity (3D FEM,
:func:`femgran.fem.magnetostatics.array_force`, as ``femgran array-force``): F, each bead onto
its magnet, and F0, bead on bead. The single bead runs at ``level=2`` (a mesh twice coarser than
the default; its error is still below 0.1 %), the array at ``level=3``, three times coarser, to
stay within seconds: its numbers can then be off by ten per cent or more, as the error estimate
printed beside each says (``docs/validation.md``: at level 1 F is within ~1.5 %).

Run: ``python docs/examples/ex06_array_forces.py``   (about 15 s)
"""

import matplotlib.pyplot as plt
import numpy as np

from femgran.fem.magnetostatics import array_force, bead_force

D, H = 10e-3, 42.94e-3  # the tall magnet (D assumed)

one = bead_force(D, H, level=2.0)  # saturating steel 440C bead, touching; a mesh twice coarser than default
print(f"one bead on one magnet: F = {one.F_N:.2f} N (estimated error {100 * one.F_error_estimate_rel:.2g} %), "
      f"B at the face centre {one.B_face_center_T:.2f} T")

arr = array_force(D, H, beads=2, polarity="alternating", level=3.0)
print(f"2 beads, alternating, level 3: F = {arr.F_N:.1f} N (+-{100 * arr.F_error_estimate_rel:.0f} %), "
      f"F0 = {arr.F0_N:.1f} N (+-{100 * arr.F0_error_estimate_rel:.0f} %), {arr.ndof} DOF, "
      f"{arr.timings_s['total']:.0f} s")
print("per bead F (N):", ", ".join(f"{f:.1f}" for f in arr.F_N_per_bead))
print("per contact F0 (N):", ", ".join(f"{f:.1f}" for f in arr.F0_N_per_contact))
print("the paper's forces: F = 10 N, F0 = 4 N")

# %%
# The forces bead by bead, beside the pull on a bead alone: the neighbours change both.
fig, ax = plt.subplots(figsize=(5.5, 3.5), layout="constrained")
x = np.arange(1, arr.beads + 1)
ax.bar(x, arr.F_N_per_bead, yerr=arr.F_error_estimate_rel * np.asarray(arr.F_N_per_bead), capsize=4,
       color="tab:blue", label="F, bead onto its magnet")
ax.bar(x[:-1] + 0.5, arr.F0_N_per_contact, width=0.3, color="tab:orange", capsize=4,
       yerr=arr.F0_error_estimate_rel * np.asarray(arr.F0_N_per_contact), label="F0, bead on bead")
ax.axhline(one.F_N, color="black", ls="--", lw=1, label="F of one bead alone")
ax.set_xticks(x, [f"bead {i}" for i in x])
ax.set_ylabel("force (N)")
ax.set_title(f"2 magnets, D = {D * 1e3:g} mm, H = {H * 1e3:g} mm, alternating", fontsize=10)
ax.legend(fontsize=8)
plt.show()
