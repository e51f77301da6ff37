"""Local process pools for the finite-element solves (geometry sweeps, the study's FEM jobs)."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
from contextlib import contextmanager

__all__ = ["THREAD_VARS", "single_threaded_children", "run_on_processes"]

#: Thread-count variables of MKL (PARDISO), OpenMP and OpenBLAS.
THREAD_VARS = ("MKL_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")


@contextmanager
def single_threaded_children():
    """Processes started inside get one BLAS/PARDISO thread each (n workers x n threads oversubscribe)."""
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    os.environ.update({k: "1" for k in THREAD_VARS})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_on_processes(fn, calls: list, workers: int, on_result) -> None:
    """Run ``fn(*args)`` for every ``args`` in ``calls`` on ``workers`` spawned processes.

    ``on_result(index, result)`` is called in this process as each call finishes (in
    completion order), so results can be stored as they arrive. Spawn, not fork: gmsh
    and MKL are not fork-safe once initialised in the parent. A failed call raises here.
    """
    with single_threaded_children():
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
            futs = {ex.submit(fn, *args): i for i, args in enumerate(calls)}
            for fu in cf.as_completed(futs):
                on_result(futs[fu], fu.result())
