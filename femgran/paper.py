"""The numbers of Allein, Tournat, Gusev & Theocharis, in one place.

Everything femgran takes from the paper — its inputs (forces, bead size, the
rough-contact length) and its measurements and fits (the 1870 Hz gap edge, the
fitted shear stiffness, the FEM flexural frequencies of its magnets) — is defined
here once and imported wherever it is used (defaults, scenes, tests, reports).
SI units; frequencies in Hz.
"""

from __future__ import annotations

__all__ = [
    "F0_N", "F_N", "BEAD_DIAMETER_M", "LAMBDA_M", "P_MASS_RATIO",
    "MEASURED_GAP_EDGE_HZ", "FITTED_KT_S_N_PER_M", "HERTZ_GAP_EDGE_HZ",
    "TALL_FLEX1_HZ", "SHORT_FLEX1_HZ", "SHORT_HEIGHT_M", "DIP_HZ", "FITTED_MODEL_GAPS_HZ",
    "EDGE_CHAIN_BEADS", "DIP_CHAIN_BEADS", "SAGITTAL_GAP_COUNT",
]

#: Bead–bead static force [N] (section II.B).
F0_N = 4.0
#: Bead–magnet static force [N] (the paper's estimate, for its tall magnet).
F_N = 10.0
#: Bead diameter [m] (5/8 inch steel 440C beads).
BEAD_DIAMETER_M = 15.875e-3
#: Elastic length of the rough-contact shear model the paper quotes [m] (K̃_S = F / lambda).
LAMBDA_M = 3e-6
#: p = m R^2 / I of a homogeneous sphere.
P_MASS_RATIO = 2.5

#: The measured upper edge of the sagittal band gap that starts at 0 Hz [Hz].
MEASURED_GAP_EDGE_HZ = 1870.0
#: The bead–magnet shear stiffness the paper fits to that edge [N/m].
FITTED_KT_S_N_PER_M = 2.36e6
#: The same edge predicted with the Hertz–Mindlin K̃_S (the corrected k = 0 root) [Hz].
HERTZ_GAP_EDGE_HZ = 3880.0
#: The dip in the measured spectra near the ZGV point [Hz].
DIP_HZ = 4570.0
#: The spectrum the 1870 Hz was read from: the 5-bead chain (x drive, x velocity), the figure's middle panel.
EDGE_CHAIN_BEADS = 5
#: The text does not say on which chain the dip was seen: the 5- and 15-bead ones are both judged.
DIP_CHAIN_BEADS = (5, 15)
#: "Three band gaps ... have been observed" (sagittal, below 15 kHz, the grey areas of the figure).
SAGITTAL_GAP_COUNT = 3
#: Those three gaps as the paper's fitted rigid model (K̃_S = 2.36e6 N/m) puts them [Hz]: the paper
#: shows them as grey areas and says they agree with the measurement; the bounds are that model's
#: sagittal gaps computed by femgran (tests/test_observables.py recomputes them).
FITTED_MODEL_GAPS_HZ = ((0.0, 1867.0), (4591.0, 4962.0), (8399.0, 8966.0))

#: First flexural frequency the paper's FEM gives for its tall magnet [Hz].
TALL_FLEX1_HZ = 3400.0
#: ... and for a 4 mm tall magnet of the same magnetization [Hz].
SHORT_FLEX1_HZ = 22700.0
#: Height of the paper's short magnets [m].
SHORT_HEIGHT_M = 4e-3
