"""Example 2: modes and compliance of the tall magnet, and the substrate stiffness it gives a bead.

Run: python docs/examples/ex02_magnet_modes.py   (needs gmsh; about 10 s)
"""

import femgran as fg
from femgran.fem.compliance import interface_compliance
from femgran.fem.magnet import magnet_modes, tall_magnet
from femgran.coupling.substrate import effective_setup, effective_substrate_stiffness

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
