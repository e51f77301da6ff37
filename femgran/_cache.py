"""The user cache of computed results: ``$FEMGRAN_CACHE_DIR`` or ``~/.cache/femgran``.

Meshes live in ``meshes/`` (see :func:`femgran.fem.meshing.mesh_cylinder`); solved
magnets, error estimates and map points in ``results/<kind>/<key>.npz``. A key is
the SHA-256 of the JSON of the inputs that define the result (plus a schema number
bumped when the computation changes), so an entry is reused exactly when its
inputs are unchanged. Entries are written atomically (temporary file + rename): a
killed run leaves complete entries or none, and a later run picks up from there.
We hash our own input records rather than pickled call arguments (joblib.Memory):
the planner must know, before anything is imported or computed, what is cached.

An entry holds numbers only — arrays and a JSON record, read with
``allow_pickle=False`` — so a cache folder copied from elsewhere cannot run code
when it is read (a pickle can). Nor is an entry trusted: it carries the SHA-256 of
its content (a truncated or edited file fails it), every floating-point array must
be finite, and each kind's reader checks shapes and physical ranges
(:class:`EntryRejected`). An entry that fails is computed again, and the cache says
so once.
"""

from __future__ import annotations

import fcntl
import hashlib
import io
import json
import os
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from ._io import atomic_write_bytes

__all__ = ["cache_dir", "result_key", "ResultCache", "Claim", "SCHEMA", "EntryRejected"]

#: Bump when a cached computation changes its meaning (2: npz + JSON entries, no pickles).
SCHEMA = 2
_META = "__meta__"
_DIGEST = "__sha256__"


class EntryRejected(ValueError):
    """A cache entry that reads but fails a check (its digest, a shape, a physical range)."""


def _digest(arrays: dict, meta_json: str) -> str:
    """SHA-256 of an entry's content: each array's name, dtype, shape and bytes, then the meta JSON."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    h.update(meta_json.encode())
    return h.hexdigest()


def cache_dir() -> Path:
    """The user cache folder: ``$FEMGRAN_CACHE_DIR`` or ``~/.cache/femgran``."""
    env = os.environ.get("FEMGRAN_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "femgran"


def result_key(kind: str, inputs: dict) -> str:
    """Hash naming the cache entry of a result of ``kind`` defined by ``inputs`` (JSON-able)."""
    payload = json.dumps({"kind": kind, "schema": SCHEMA, "inputs": inputs}, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:32]


class ResultCache:
    """Results under ``folder/results`` (``folder`` default: :func:`cache_dir`) as npz files.

    An entry is a record: a dict of numeric arrays and a JSON-able dict.
    ``enabled=False`` stores and finds nothing (every result is computed). A folder
    that cannot be written (read-only, or a file in its place) is found out at
    creation: ``problem`` then says why, once, and nothing is stored.
    """

    def __init__(self, folder: str | os.PathLike | None = None, enabled: bool = True):
        self.folder = (Path(folder) if folder is not None else cache_dir()) / "results"
        self.enabled = enabled
        self.problem = self._check_writable() if enabled else None
        #: (kind, key, reason) of each entry that was read and rejected (then computed again).
        self.rejected: list = []

    def _check_writable(self) -> str | None:
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=self.folder):
                pass
        except OSError as exc:
            return f"the result cache {self.folder} cannot be written ({exc.strerror or exc}): nothing is cached"
        return None

    def path(self, kind: str, key: str) -> Path:
        """File of an entry."""
        return self.folder / kind / f"{key}.npz"

    def has(self, kind: str, key: str) -> bool:
        """Whether a readable entry exists (its file is there and opens as a complete record)."""
        return self.load(kind, key) is not None

    def load(self, kind: str, key: str) -> tuple[dict, dict] | None:
        """The stored record (arrays, meta), or None when absent, unreadable or failing the generic checks
        (its digest, finite arrays; :meth:`read` adds the kind's own)."""
        return self.read(kind, key, lambda arrays, meta: (arrays, meta))

    def read(self, kind: str, key: str, build):
        """``build(arrays, meta)`` of the stored record, or None when absent, unreadable or failing a check.

        ``build`` makes the kind's result from the record and checks it (shapes, physical ranges),
        raising ValueError, KeyError, TypeError or IndexError on a bad entry. Before it, the entry's
        digest must match and every floating-point array must be finite. A rejected entry is said
        once on stderr (:attr:`rejected` lists them all) and is computed again by the caller.
        """
        p = self.path(kind, key)
        if not self.enabled or not p.is_file():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files if k not in (_META, _DIGEST)}
                meta_json = str(z[_META])
                digest = str(z[_DIGEST]) if _DIGEST in z.files else None
            meta = json.loads(meta_json)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):  # corrupted: recompute
            return None
        try:
            if digest != _digest(arrays, meta_json):
                raise EntryRejected("its content does not match its SHA-256" if digest else "it has no digest")
            for k, a in arrays.items():
                if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
                    raise EntryRejected(f"{k} holds NaN or inf")
            if not isinstance(meta, dict):
                raise EntryRejected("its record is not a table")
            return build(arrays, meta)
        except (EntryRejected, ValueError, KeyError, TypeError, IndexError) as exc:
            self._reject(kind, key, str(exc) or type(exc).__name__)
            return None

    def _reject(self, kind: str, key: str, why: str) -> None:
        self.rejected.append((kind, key, why))
        if len(self.rejected) == 1:
            reason = " ".join(why.split())[:120]
            print(f"femgran: cache entry {kind}/{key[:12]} failed its check ({reason}): computing it again "
                  "(further rejected entries are not listed)", file=sys.stderr, flush=True)

    def claim(self, kind: str, key: str, wait: bool = False) -> "Claim | None":
        """The right to compute an entry, or None while another process holds it (``wait``: block until free).

        An advisory lock on ``<key>.lock`` (flock): two runs sharing a cache compute each
        entry once; the kernel releases the lock of a process that dies. Without a
        usable cache every claim is granted.
        """
        if not self.enabled or self.problem is not None:
            return Claim(None)
        p = self.path(kind, key).with_suffix(".lock")
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(p, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:
            return Claim(None)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        return Claim(fd)

    def store(self, kind: str, key: str, arrays: dict, meta: dict) -> None:
        """Store a record atomically; skipped when the cache cannot be written."""
        if not self.enabled or self.problem is not None:
            return
        buf = io.BytesIO()
        arrays = {k: np.asarray(v) for k, v in arrays.items()}
        meta_json = json.dumps(meta)
        np.savez(buf, **arrays, **{_META: np.array(meta_json), _DIGEST: np.array(_digest(arrays, meta_json))})
        try:
            atomic_write_bytes(self.path(kind, key), buf.getvalue())
        except OSError as exc:
            first = self.problem is None
            self.problem = (f"the result cache {self.folder} cannot be written ({exc.strerror or exc}): "
                            "results from here on are not cached")
            if first:  # a full disk mid-run: said once, the computation goes on
                print(f"femgran: {self.problem}", file=sys.stderr, flush=True)


class Claim:
    """A held :meth:`ResultCache.claim`; ``release()`` (or garbage collection) frees it."""

    def __init__(self, fd: int | None):
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the flock
            self._fd = None

    def __del__(self):
        self.release()
