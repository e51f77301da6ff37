"""The user cache of computed results: ``$FEMGRAN_CACHE_DIR`` or ``~/.cache/femgran``.

Meshes live in ``meshes/`` (see :func:`femgran.fem.meshing.mesh_cylinder`); solved
magnets, error estimates and map points in ``results/<kind>/<key>.pkl``. A key is
the SHA-256 of the JSON of the inputs that define the result (plus a schema number
bumped when the computation changes), so an entry is reused exactly when its
inputs are unchanged. Entries are written atomically (temporary file + rename): a
killed run leaves complete entries or none, and a later run picks up from there.
We hash our own input records rather than pickled call arguments (joblib.Memory):
the planner must know, before anything is imported or computed, what is cached.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from pathlib import Path

from ._io import atomic_write_bytes

__all__ = ["cache_dir", "result_key", "ResultCache"]

#: Bump when a cached computation changes its meaning.
SCHEMA = 1


def cache_dir() -> Path:
    """The user cache folder: ``$FEMGRAN_CACHE_DIR`` or ``~/.cache/femgran``."""
    env = os.environ.get("FEMGRAN_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "femgran"


def result_key(kind: str, inputs: dict) -> str:
    """Hash naming the cache entry of a result of ``kind`` defined by ``inputs`` (JSON-able)."""
    payload = json.dumps({"kind": kind, "schema": SCHEMA, "inputs": inputs}, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:32]


class ResultCache:
    """Pickled results under ``folder/results`` (``folder`` default: :func:`cache_dir`).

    ``enabled=False`` stores and finds nothing (every result is computed).
    """

    def __init__(self, folder: str | os.PathLike | None = None, enabled: bool = True):
        self.folder = (Path(folder) if folder is not None else cache_dir()) / "results"
        self.enabled = enabled

    def path(self, kind: str, key: str) -> Path:
        """File of an entry."""
        return self.folder / kind / f"{key}.pkl"

    def has(self, kind: str, key: str) -> bool:
        """Whether an entry exists (it may still fail to load, then it is recomputed)."""
        return self.enabled and self.path(kind, key).is_file()

    def load(self, kind: str, key: str):
        """The stored object, or None when absent or unreadable."""
        if not self.has(kind, key):
            return None
        try:
            with open(self.path(kind, key), "rb") as fh:
                return pickle.load(fh)
        except Exception:  # corrupted or from an incompatible version: recompute
            return None

    def store(self, kind: str, key: str, obj) -> None:
        """Store ``obj`` atomically; a read-only cache is silently skipped."""
        if not self.enabled:
            return
        try:
            atomic_write_bytes(self.path(kind, key), pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))
        except OSError:
            pass
