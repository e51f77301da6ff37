import math

import numpy as np
import pytest

from femgran.lattice.contact import paper_setup


@pytest.fixture(scope="session")
def paper():
    """The paper's chain with the Hertzian substrate shear stiffness."""
    return paper_setup()


def omega2_sorted(bands, plane, omega0):
    """Omega^2 = (omega / omega0)^2 of one plane, shape (nk, 3)."""
    f = bands.in_plane(plane).frequencies
    return (2 * math.pi * f / omega0) ** 2


def paper_Ds(q, eta1, eta2, eta3, p):
    """The paper's sagittal dynamical matrix D^s (eq. 5), typed as printed."""
    s, c = np.sin(q), np.cos(q)
    return np.array([
        [-4 * eta1 * s**2 - eta2, 0, eta2],
        [0, -4 * s**2 - eta3, 4j * s * c],
        [eta2 * p, -4j * p * s * c, -4 * p * c**2 - eta2 * p],
    ])


def paper_DH(q, eta2, eta4, eta5, p):
    """The paper's horizontal dynamical matrix D^H (eq. 6), typed as printed."""
    s, c = np.sin(q), np.cos(q)
    return np.array([
        [-4 * s**2 - eta2, eta2, 4j * s * c],
        [eta2 * p, -4 * eta4 * p * s**2 - eta2 * p, 0],
        [-4j * p * s * c, 0, -4 * p * c**2 - eta5 * p],
    ])
