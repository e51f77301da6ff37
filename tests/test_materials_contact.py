"""Materials and Hertz–Mindlin contacts against the paper and independent formulas."""

import math

import pytest

from femgran.lattice.contact import (
    contact_radius,
    effective_modulus,
    effective_shear_modulus,
    hertz_identical_spheres,
    hertz_sphere_on_flat,
    paper_setup,
    rough_shear_stiffness,
)
from femgran.materials import NDFEB, STEEL_440C, Material, lame_parameters


def sig3(x):
    """x rounded to 3 significant figures."""
    return float(f"{x:.3g}")


# the paper's section II.B values
PAPER = {"K_N": 1.05e7, "K_T": 4.44e-2, "Kt_N": 1.63e7, "Kt_S": 1.38e7, "Kt_T": 1.16e-1,
         "eta1": 1.21, "eta2": 1.60, "eta3": 1.89, "eta4": 8.18e-5, "eta5": 2.14e-4, "p": 2.5}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_stiffnesses_three_figures(paper, name):
    assert sig3(paper.as_dict()[name]) == pytest.approx(PAPER[name], rel=1e-12)


def test_paper_bead_bead_shear_truncated(paper):
    # the paper prints K_S = 8.62e6; its own formula gives 8.6286e6, i.e. the paper
    # truncated rather than rounded this one figure (its K_N = 1.0478e7 is rounded up)
    assert 8.62e6 <= paper.K_S < 8.63e6


def test_shear_equals_mindlin_8_G_a():
    # independent form: K_S = 8 G* a with the Hertz contact radius
    R = 7.9375e-3
    for F in (0.5, 4.0, 37.0):
        a = contact_radius(F, R / 2, effective_modulus(STEEL_440C, STEEL_440C))
        G = effective_shear_modulus(STEEL_440C, STEEL_440C)
        assert hertz_identical_spheres(F, R, STEEL_440C).shear == pytest.approx(8 * G * a, rel=1e-13)


def test_identical_spheres_is_the_two_material_law_with_equal_materials():
    # K_N of identical spheres = 3/2 (4/3 E* sqrt(R/2))^(2/3) F^(1/3) with E* = E / (2 (1 - nu^2))
    R, F = 5e-3, 3.0
    E_star = effective_modulus(STEEL_440C, STEEL_440C)
    K_N = 1.5 * (4 / 3 * E_star * math.sqrt(R / 2)) ** (2 / 3) * F ** (1 / 3)
    assert hertz_identical_spheres(F, R, STEEL_440C).normal == pytest.approx(K_N, rel=1e-13)


def test_hertz_normal_is_derivative_of_force_law():
    # K_N = dF/d(delta) of F = 4/3 E* sqrt(R) delta^(3/2): finite difference in delta
    R = 7.9375e-3
    E_star = effective_modulus(STEEL_440C, NDFEB)

    def force(d):
        return 4 / 3 * E_star * math.sqrt(R) * d**1.5

    F = 10.0
    delta = (F / (4 / 3 * E_star * math.sqrt(R))) ** (2 / 3)
    h = delta * 1e-5
    K_fd = (force(delta + h) - force(delta - h)) / (2 * h)
    assert hertz_sphere_on_flat(F, R, STEEL_440C, NDFEB).normal == pytest.approx(K_fd, rel=1e-8)
    # and the contact radius is sqrt(R delta)
    assert contact_radius(F, R, E_star) == pytest.approx(math.sqrt(R * delta), rel=1e-12)


def test_rough_model_paper_value():
    assert sig3(rough_shear_stiffness(10.0, 3e-6)) == 3.33e6


def test_lame_by_hand():
    lam, mu = lame_parameters(200e9, 0.25)
    assert lam == pytest.approx(80e9) and mu == pytest.approx(80e9)


@pytest.mark.parametrize("kw, word", [
    ({"E": -1.0}, "E"), ({"E": 0.0}, "E"), ({"nu": 0.5}, "nu"), ({"nu": -1.0}, "nu"),
    ({"rho": 0.0}, "rho"), ({"E": float("nan")}, "E"), ({"rho": float("inf")}, "rho"),
])
def test_material_rejects_bad_values(kw, word):
    args = {"E": 200e9, "nu": 0.3, "rho": 7650.0}
    args.update(kw)
    with pytest.raises(ValueError, match=word):
        Material(**args)


@pytest.mark.parametrize("kw, word", [
    ({"F0": -4.0}, "F0"), ({"F": 0.0}, "F"), ({"bead_diameter": float("nan")}, "diameter"),
    ({"p": 0.0}, "p"), ({"shear_model": "smooth"}, "shear_model"), ({"Kt_S": -1.0}, "Kt_S"),
    ({"shear_model": "rough", "elastic_length": 0.0}, "lambda"),
])
def test_setup_rejects_bad_values(kw, word):
    with pytest.raises(ValueError, match=word):
        paper_setup(**kw)
