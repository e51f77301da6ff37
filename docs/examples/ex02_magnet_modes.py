"""
A magnet's modes, compliance and the substrate stiffness it gives a bead
========================================================================

The tall magnet (D = 10 mm, assumed; H = 42.94 mm) meshed coarsely with curved P2 tetrahedra
(gmsh + scikit-fem): its lowest modes, classified; the static compliance at the contact point;
the bead–magnet contact in series with it, and the lower gap edge that gives. Then pictures of
the first modes. About 10 s cold, a second with the result cache warm.

Run: ``python docs/examples/ex02_magnet_modes.py``
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
from PIL import Image

import femgran as fg
from femgran.fem.compliance import interface_compliance
from femgran.fem.magnet import magnet_modes, tall_magnet
from femgran.coupling.substrate import effective_setup, effective_substrate_stiffness
from femgran.report.modeshapes import render_mode_png

spec = tall_magnet(mesh_size=3e-3)  # D = 10 mm (assumed), H = 42.94 mm; a coarse mesh for speed
model, modes, timings = magnet_modes(spec, n=6)
for rec in modes.records():
    print(f"{rec['f_Hz']:10.1f} Hz  {rec['kind']:<10} {rec['polarisation'] or ''}")

ic = interface_compliance(model)  # face coupling, static
c = ic.diagonal(ic.matrix)
print(f"lateral compliance at the contact point: {c['lateral_m_per_N']:.3e} m/N")

chain = fg.paper_setup()  # Hertzian contact
eff = effective_substrate_stiffness(chain.Kt_S, chain.Kt_N, chain.Kt_T, c["lateral_m_per_N"],
                                    c["axial_m_per_N"], c["twist_rad_per_Nm"])
edge = fg.lower_gap_edge_Hz(effective_setup(chain, eff))
print(f"K̃_S: contact {eff.Kt_S_contact:.3g} N/m -> on the magnet {eff.Kt_S_eff:.3g} N/m; "
      f"gap edge {edge:.0f} Hz (measured 1870 Hz)")

# %%
# The mode shapes, drawn off-screen with pyvista (:func:`femgran.report.modeshapes.render_mode_png`:
# the deformed magnet coloured by the displacement magnitude), here the first four modes.
records = modes.records()
fig, axes = plt.subplots(1, 4, figsize=(10, 4), layout="constrained")
with tempfile.TemporaryDirectory() as tmp:
    for i, ax in enumerate(axes):
        png = render_mode_png(model, modes.shapes[:, i], Path(tmp) / f"mode{i}.png", window_size=(360, 560))
        ax.imshow(Image.open(png))
        r = records[i]
        ax.set_title(f"{r['f_Hz']:.0f} Hz\n{r['kind']} {r['polarisation'] or ''}", fontsize=9)
        ax.set_axis_off()
plt.show()
