"""Fixtures for the whole suite (helpers and tolerances: ``_support.py``)."""

import os

# ``pytest -n N`` runs N worker processes, one per core: each gets one BLAS / LAPACK / MKL
# (PARDISO) thread, or N workers x their default threads oversubscribe the cores (a 5 s FEM test
# took 21 s that way on 2 shared cores). Set before numpy or MKL is loaded; a value the user set
# is kept; the subprocesses the tests start inherit it.
if os.environ.get("PYTEST_XDIST_WORKER"):
    for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")

import pytest  # noqa: E402

from femgran.lattice.contact import paper_setup


@pytest.fixture(scope="session", autouse=True)
def _isolated_result_cache(tmp_path_factory):
    """Every test session (each xdist worker) gets its own empty result and mesh cache.

    Nothing reads or writes the user's ``~/.cache/femgran`` (or a ``FEMGRAN_CACHE_DIR`` set
    outside): a suite run is cold and leaves no trace. Session-scoped so that module-scoped
    fixtures are covered too; a test that needs a cache of its own (cold-run, reuse or
    corruption checks) points ``FEMGRAN_CACHE_DIR`` at its ``tmp_path`` itself.
    """
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FEMGRAN_CACHE_DIR", str(tmp_path_factory.mktemp("femgran-cache")))
        yield


@pytest.fixture(scope="session")
def paper():
    """The paper's chain with the Hertzian substrate shear stiffness."""
    return paper_setup()
