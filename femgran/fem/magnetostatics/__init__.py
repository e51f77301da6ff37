"""The static pull of an axially magnetised NdFeB cylinder on a steel sphere on its axis (DESIGN §10).

Formulation
    Axisymmetric magnetostatics in the (r, z) half-plane (z the magnet's axis, base at z = 0, top
    face at z = H: DESIGN §1's y) with the azimuthal vector potential A_φ itself, not ψ = r A_φ:
    B_r = -∂A/∂z, B_z = A/r + ∂A/∂r. With A = 0 on the axis, A/r of a P2 function is bounded, so
    the energy density ν |B|² r is integrated accurately; the ψ form's weight 1/r makes the exact
    energy of discrete functions linear in r at the axis infinite, which quadrature only hides.
    Isoparametric P2 triangles (:class:`skfem.MeshTri2`): mid-edge nodes on the true circles.
    Magnet: B = μ0 μ_rec H + B_r e_z, i.e. reluctivity ν_m = 1/(μ0 μ_rec) and the source
    ∫ ν_m B_r e_z · curl v, the volume form of its side-surface magnetisation current (μ_rec = 1 is
    the rigid magnetisation of the closed-form field; μ_rec > 1 lets the field of the bead and of the
    magnet itself change M slightly).
Open boundary
    Exact, by a Kelvin transformation: the air is a half-disc of radius R0 about (0, z_c); the
    exterior ρ > R0 is inverted (x' = R0² x/ρ² about that centre, conformal in the (r, z) plane)
    onto a second half-disc. With A' = (R0/ρ')² A its energy is the same A-form weighted by
    (ρ'/R0)², and A' = A on the shared circle (its DOFs are identified; gmsh meshes the two arcs
    periodically). Infinity is the image disc's centre, on the axis (A' = 0).
Mesh
    gmsh (in-process) with one analytic size field: two elements across the gap g + r²/2a at its
    centre, growing away from the gap's mid-plane; graded at the magnet's corners (log-singular
    field); min(R, H)/8 in the magnet, a/12 in the sphere, growing 0.3 per unit distance into the air.
    ``level`` scales every size; level 1 gives F to ~1e-5 (F converges at about order 3 in h).
Sphere
    Linear μ_r, or the Fröhlich–Kennelly anhysteretic curve B = μ0 H + J_s H/(H + H_a),
    H_a = J_s/(μ0 (μ_i - 1)) (Fröhlich 1881, Kennelly 1891; common in FEM because H(B) is a root of
    a quadratic, so ν(|B|), dH/dB and the energy density ∫H dB are explicit), solved by Newton with
    an energy line search and the differential reluctivity ν I + (dH/dB - ν) B̂B̂ (SPD).
    ``"steel-440C"``: J_s = 1.35 T, μ_i = 850, the middle of the ranges a published table gives for
    martensitic stainless steels (saturation flux density 1.3-1.4 T, relative permeability 750-950;
    NeoMag Co., "Magnetism of Stainless Steel", neomag.jp glossary, whose martensitic examples include
    SUS440F, the free-machining 440C). It is a class value, not a measured 440C curve (none was found
    to cite); in the Fröhlich curve μ_i is also the maximum permeability. ``benchmarks/bench_force.py``
    prints how F depends on both.
Force
    F_z = -∫_air T_zj ∂_j w dV, T = ν0 (B B - ½ B² I): the volume (weighted) Maxwell stress with w
    the P1 hat function equal to 1 on the sphere's nodes (Coulomb's one-element "eggshell"). On FEM
    fields this is the derivative of the discrete energy under a virtual motion of that layer, so it
    converges like the energy, where a contour integral of pointwise B² converges like B and is
    worst in the thin gap where the pull is made. Cross-check, virtual work: F = dΠ/dg from the
    energy Π = ∫ W(B) dV - ∫ source · A (minus the co-energy at the solution) at g ± δ, the mesh
    morphed by a harmonic displacement in a shell about the sphere, so both share one mesh
    (remeshing noise would swamp F δ).
Contact
    g = 0 is geometrically singular: ``gap=0`` solves at 20, 10, 5 µm and extrapolates the quadratic
    in g to 0 (F is linear in g there, the differences halve); its uncertainty is the change from
    the linear extrapolation through the two smallest gaps. The mesh error is a two-level Richardson
    estimate (sizes h and 2h, order 2 assumed: conservative).
Arrays
    :func:`array_force` (``array.py``, mesh ``array_mesh.py``): F and F0 of N beads on N magnets (and
    the periodic cell), 3D total scalar potential on P1 tetrahedra, nonlinear beads;
    :func:`multipole_array_force` (``array_multipole.py``): linear beads by spherical-harmonic
    multipoles on magpylib's exact magnet field, the independent check.
Tables
    :func:`force_table` (``table.py``): F over diameters x heights, every entry a :func:`bead_force`
    call cached in femgran's result cache (kind ``"bead-force"``), the missing ones on local processes.
"""

from .api import bead_force, magnet_field, sphere_in_uniform_field
from .array import ArrayForceResult, array_force, hertz_radius
from .array_multipole import multipole_array_force
from .model import BH_CURVES, BR_T, MU0, RECOIL_MU, FieldResult, ForceResult, FrohlichCurve
from .table import ForceTable, force_table

__all__ = ["BR_T", "RECOIL_MU", "MU0", "FrohlichCurve", "BH_CURVES", "ForceResult", "FieldResult",
           "bead_force", "magnet_field", "sphere_in_uniform_field", "ForceTable", "force_table",
           "ArrayForceResult", "array_force", "hertz_radius", "multipole_array_force"]
