"""Local process pools for the finite-element solves (geometry sweeps, the study's FEM jobs).

Workers are spawned (gmsh and MKL are not fork-safe once initialised in the
parent), get one BLAS/PARDISO thread each, and die with their parent: on Linux
each worker asks the kernel for SIGKILL when its parent dies (``PR_SET_PDEATHSIG``),
so a killed ``femgran run`` leaves no orphan solving on. An interrupted pool
(Ctrl-C, SIGTERM) is terminated at once rather than waited for; results already
handed to ``on_result`` are kept.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import multiprocessing as mp
import os
import signal
import sys
from contextlib import contextmanager

__all__ = ["THREAD_VARS", "single_threaded_children", "one_blas_thread", "refuse_in_a_bootstrapping_worker", "run_on_processes", "run_on_dask", "check_scheduler",
           "die_with_parent", "kill_workers", "map_forked", "start_forked", "fork_is_safe"]

#: Thread-count variables of MKL (PARDISO), OpenMP and OpenBLAS.
THREAD_VARS = ("MKL_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
_PR_SET_PDEATHSIG = 1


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


def refuse_in_a_bootstrapping_worker(what: str) -> None:
    """A RuntimeError when called while a spawned worker imports the main module (a user's script without
    ``if __name__ == "__main__":`` re-runs itself in every worker): the worker would wait for the cache entries
    its parent has claimed, and the parent for the worker — a hang, never an answer. The stdlib's own test
    (``multiprocessing.spawn._check_not_importing_main``)."""
    if getattr(mp.current_process(), "_inheriting", False):
        raise RuntimeError(f"{what} was called while a spawned worker imported the main module: a script that "
                           "runs it with workers > 1 needs `if __name__ == '__main__':` (else each worker would "
                           "wait for the entries its parent is computing)")


_CONTROLLER = []


def one_blas_thread():
    """A context with one BLAS thread in this process (threadpoolctl): for stacks of small dense problems
    (a chain's tens of unknowns), where threads only contend — with each other, and on a loaded machine with
    every other process (OpenBLAS's spinning threads made the study's lattice side up to 3x slower there).
    The libraries are looked up once per process (that reads /proc and costs milliseconds)."""
    if not _CONTROLLER:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api="blas")


def die_with_parent(parent_pid: int | None = None) -> None:
    """Worker initializer: get SIGKILL when the parent dies (Linux); ignore Ctrl-C (the parent handles it).

    ``parent_pid``: the parent's pid, to catch a parent that died before the request took effect.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # no prctl here: workers then outlive a SIGKILLed parent
        return
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)


def _call(job):
    i, fn, args = job
    return i, fn(*args)


def kill_workers(pool) -> None:
    """Stop a process pool's workers now (the solves still running are not waited for)."""
    kill = getattr(pool, "kill_workers", None)  # Python >= 3.14
    if kill is not None:
        kill()
    else:
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            proc.kill()
    pool.shutdown(wait=True, cancel_futures=True)


def run_on_processes(fn, calls: list, workers: int, on_result, names: list | None = None) -> None:
    """Run ``fn(*args)`` for every ``args`` in ``calls`` on ``workers`` spawned processes.

    ``on_result(index, result)`` is called in this process as each call finishes (in
    completion order), so results can be stored as they arrive. A failed call raises
    here; so does an interrupt, after the workers are terminated. ``workers <= 1`` (or a
    single call) runs the calls in this process, in order.

    A worker that dies (killed, out of memory) never leaves the run waiting: the calls it may
    have held are run once more on a fresh pool, and if a worker dies again a
    :class:`~femgran.errors.ComputationError` names them (``names[i]``, else ``job i+1``).
    """
    import concurrent.futures as cf
    from concurrent.futures.process import BrokenProcessPool

    from .errors import ComputationError

    refuse_in_a_bootstrapping_worker("run_on_processes")
    if workers <= 1 or len(calls) <= 1:
        for i, args in enumerate(calls):
            on_result(i, fn(*args))
        return
    todo = list(range(len(calls)))
    for attempt in (1, 2):
        # the pool spawns its workers on submit, not on construction: both inside, or they would start with
        # the parent's thread counts (2 workers x 2 MKL threads on 2 cores made every solve ~3x slower)
        with single_threaded_children():
            pool = cf.ProcessPoolExecutor(min(workers, len(todo)), mp_context=mp.get_context("spawn"),
                                          initializer=die_with_parent, initargs=(os.getpid(),))
            futures = {pool.submit(_call, (i, fn, calls[i])): i for i in todo}
        lost = []
        try:
            for fut in cf.as_completed(futures):
                try:
                    i, res = fut.result()
                except BrokenProcessPool:
                    lost.append(futures[fut])
                    continue
                on_result(i, res)
        except BaseException:
            kill_workers(pool)
            raise
        pool.shutdown(wait=True)
        if not lost:
            return
        todo = sorted(lost)
    label = [names[i] if names else f"job {i + 1} of {len(calls)}" for i in todo]
    raise ComputationError(f"a worker process died twice (killed, or out of memory{_main_guard_hint()}) while "
                           f"solving {', '.join(label[:3])}{' and others' if len(label) > 3 else ''}")


def _main_guard_hint() -> str:
    """Where this process runs a user's script, the other reason its spawned workers die at once: a script
    without ``if __name__ == "__main__":`` re-runs itself in each of them (see the workers' tracebacks)."""
    import re

    main = sys.modules.get("__main__")
    spec = getattr(main, "__spec__", None)
    path = getattr(main, "__file__", None)
    if path is None or (spec is not None and spec.name.startswith("femgran")):
        return ""
    try:  # a script with the guard (the installed `femgran` command's, say) is not the cause
        with open(path, encoding="utf-8", errors="replace") as fh:
            if re.search(r"^\s*if\s+__name__\s*==\s*['\"]__main__['\"]\s*:", fh.read(), re.M):
                return ""
    except OSError:
        pass
    return ("; or a script that starts workers without `if __name__ == '__main__':`, which each worker "
            "re-runs on starting")


#: Modules whose state does not survive a fork: MKL's OpenMP runtime (through pypardiso) once loaded,
#: gmsh while it is initialised (a finalised gmsh holds no model; the children never call it).
_FORK_UNSAFE = ("pypardiso",)
_FORK_UNSAFE_WHILE_INITIALISED = ("gmsh",)
_FORKED = []  # the function a forked pool's children call (inherited, never pickled)


def fork_is_safe() -> bool:
    """Whether this process may fork workers: Linux, nothing fork-unsafe loaded (:data:`_FORK_UNSAFE`) and
    gmsh not initialised."""
    if not (sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()):
        return False
    if any(m in sys.modules for m in _FORK_UNSAFE):
        return False
    return not any(m in sys.modules and getattr(sys.modules[m], "isInitialized", lambda: 1)()
                   for m in _FORK_UNSAFE_WHILE_INITIALISED)


def _forked_call(i):
    return i, _FORKED[-1](i)


def map_forked(fn, n: int, workers: int | None = None) -> list:
    """``[fn(i) for i in range(n)]``, on ``workers`` forked processes when :func:`fork_is_safe`.

    For many small pure computations on data this process already holds (the lattice side of a
    study): the children inherit ``fn`` and everything it refers to, so only the indices and the
    results (which must pickle) travel, and a child starts in milliseconds, where a spawned one
    imports NumPy and SciPy first. Each child gets one BLAS thread and dies with its parent. Where
    forking is unsafe, or ``workers <= 1`` (default: the CPUs this process may use), it runs here.
    """
    if workers is None:
        workers = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    workers = max(1, min(int(workers), n))
    if workers <= 1 or not fork_is_safe():
        return [fn(i) for i in range(n)]
    out = [None] * n
    _FORKED.append(fn)
    try:
        with single_threaded_children():
            pool = mp.get_context("fork").Pool(workers, initializer=_forked_child, initargs=(os.getpid(),))
        try:
            for i, res in pool.imap_unordered(_forked_call, range(n)):
                out[i] = res
        except BaseException:
            pool.terminate()
            raise
        pool.close()
        pool.join()
    finally:
        _FORKED.pop()
    return out


class ForkedCall:
    """``fn()`` computing in one forked child beside this process's own work (:func:`start_forked`).

    :meth:`result` waits for it and returns ``(value, seconds)``, the child's own compute time; a failure
    in the child raises there, with the child's traceback as its cause. Where forking is unsafe the call
    ran in this process at the start. The child is a plain (not daemonic) process, so ``fn`` may start
    pools of its own; one never waited for is killed when this object goes or the interpreter exits.
    """

    def __init__(self, fn):
        import time
        import weakref

        self._proc = self._conn = None
        if not fork_is_safe():
            t = time.perf_counter()
            self._done = (fn(), time.perf_counter() - t)
            return
        self._done = None
        ctx = mp.get_context("fork")
        self._conn, child_end = ctx.Pipe(duplex=False)
        # fn travels by the fork itself (a forked Process's arguments are not pickled)
        self._proc = ctx.Process(target=_forked_one_call, args=(child_end, os.getpid(), fn), daemon=False)
        try:
            self._proc.start()
        finally:
            child_end.close()
        # a child nobody waits for would keep the interpreter's exit waiting on its full pipe: killed instead
        self._reaper = weakref.finalize(self, _kill_process, self._proc)

    def result(self) -> tuple:
        """(``fn()``, the seconds it took in the child)."""
        import pickle

        from .errors import ComputationError

        if self._done is None:
            received = False
            try:
                status, payload, trace = self._conn.recv()
                received = True
            except EOFError:
                self._proc.join(timeout=1.0)
                raise ComputationError(f"a forked child died (exit code {self._proc.exitcode}) before it "
                                       "returned its result (killed, or out of memory)") from None
            finally:
                self.close(kill=not received)  # interrupted while waiting (Ctrl-C): at once
            if status == "ok":
                self._done = payload
            else:
                try:
                    exc = pickle.loads(payload)
                except Exception:  # pickled, but it does not rebuild here: say it in words
                    exc = ComputationError(f"the forked child failed:\n{trace}")
                raise exc from _ChildTraceback(trace)
        return self._done

    def check(self) -> None:
        """If the child has finished, take its result now: a failure raises here, before the caller's next stage."""
        if self._done is None and self._proc is not None and self._conn.poll():
            self.result()

    def close(self, kill: bool = False) -> None:
        """Stop the child (still computing, its result is dropped); ``kill``: at once, not after a second's grace."""
        if self._proc is not None:
            if self._proc.is_alive() and not kill:
                self._proc.join(timeout=1.0)  # it exits once its result is sent
            _kill_process(self._proc)
            self._conn.close()
            self._reaper.detach()
            self._proc = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close(kill=exc[0] is not None)  # the parent failed: the child's work is moot


class _ChildTraceback(Exception):
    """The traceback of a forked child's exception, as text (the cause of the exception raised here)."""

    def __str__(self):
        return "\n" + self.args[0]


def _kill_process(proc) -> None:
    if proc.is_alive():
        proc.kill()
    proc.join()


def _forked_one_call(conn, parent_pid: int, fn) -> None:
    import pickle
    import time
    import traceback

    _forked_child(parent_pid)
    t = time.perf_counter()
    try:
        msg = ("ok", (fn(), time.perf_counter() - t), "")
    except BaseException as exc:  # handed to the parent, which raises it
        trace = traceback.format_exc()
        try:
            msg = ("error", pickle.dumps(exc), trace)
        except Exception:  # the exception does not pickle: its words do
            msg = ("error", pickle.dumps(RuntimeError(f"the forked child failed with {exc!r}")), trace)
    try:
        conn.send(msg)
    except Exception as exc:  # the result does not pickle
        conn.send(("error", pickle.dumps(RuntimeError(f"a forked child's result could not be sent back: "
                                                      f"{exc!r}")), ""))
    conn.close()


def start_forked(fn) -> ForkedCall:
    """Start ``fn()`` in a forked child while this process goes on (as :func:`map_forked`'s children: one
    BLAS thread, dies with its parent; the result must pickle); where forking is unsafe, run it here now.
    Use it as a context manager, or call :meth:`ForkedCall.result`; a child not waited for is killed (on leaving
    the context, when the call is collected, or at the interpreter's exit)."""
    return ForkedCall(fn)


def _forked_child(parent_pid: int) -> None:
    from threadpoolctl import threadpool_limits

    die_with_parent(parent_pid)
    threadpool_limits(1)  # the BLAS pool inherited from the parent: one thread per child


def _client(address: str, timeout_s: float):
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - the dask extra is not installed
        raise ValueError("--scheduler needs dask.distributed: pip install 'femgran[dask]'") from exc
    try:
        return Client(address, timeout=timeout_s)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ValueError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from exc


def check_scheduler(address: str, timeout_s: float = 10.0) -> None:
    """A ValueError unless the Dask scheduler at ``address`` answers (checked before any work starts)."""
    _client(address, timeout_s).close()


def run_on_dask(fn, calls: list, address: str, on_result, timeout_s: float = 10.0) -> None:
    """Run ``fn(*args)`` for every ``args`` in ``calls`` on the Dask distributed cluster at ``address``.

    The same contract as :func:`run_on_processes`: ``on_result(index, result)`` in this process as
    each call finishes; a failed call raises here. A scheduler that cannot be reached, or a missing
    ``dask.distributed``, is a ValueError (bad input: the address).
    """
    from distributed import as_completed

    client = _client(address, timeout_s)
    try:
        futures = [client.submit(fn, *args, pure=False) for args in calls]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in as_completed(futures):
            on_result(index[fut.key], fut.result())
    finally:
        client.close()
