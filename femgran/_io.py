"""Output helpers: atomic file writes and provenance records."""

from __future__ import annotations

import csv
import io
import json
import os
import platform
import sys
import tempfile
import shutil
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import scipy

from ._version import __version__

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_mesh", "write_json", "write_csv", "provenance", "staged_output",
           "check_output_folder", "is_femgran_output", "check_user_file", "read_user_bytes", "read_user_text",
           "USER_TEXT_MAX_BYTES"]

#: Largest text file (scene, spectrum CSV) femgran reads from a user: 64 MiB is ~2 million CSV rows,
#: twenty times what a scene may use, and bounded where /dev/zero is not.
USER_TEXT_MAX_BYTES = 64 * 2**20


def check_user_file(path: str | os.PathLike, what: str, max_bytes: int) -> Path:
    """``path`` if it is a regular file of at most ``max_bytes``; else a ValueError naming it.

    Checked with ``stat`` before anything opens the file, so a FIFO (which would block the
    open), a device (``/dev/zero``, unbounded) or a folder is refused without reading.
    """
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise ValueError(f"{what} {_shown(path)}: no such file") from None
    except OSError as exc:
        raise ValueError(f"{what} {_shown(path)}: cannot read it ({exc.strerror or type(exc).__name__})") from None
    import stat as _stat
    if not _stat.S_ISREG(st.st_mode):
        kind = ("a folder" if _stat.S_ISDIR(st.st_mode) else "a FIFO" if _stat.S_ISFIFO(st.st_mode)
                else "a device" if _stat.S_ISCHR(st.st_mode) or _stat.S_ISBLK(st.st_mode)
                else "a socket" if _stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise ValueError(f"{what} {_shown(path)} is {kind}: give a regular file")
    if st.st_size > max_bytes:
        raise ValueError(f"{what} {_shown(path)} is {st.st_size / 2**20:.1f} MiB: at most "
                         f"{max_bytes / 2**20:g} MiB are read")
    return path


def read_user_bytes(path: str | os.PathLike, what: str, max_bytes: int = USER_TEXT_MAX_BYTES) -> bytes:
    """The bytes of a user's regular file of at most ``max_bytes`` (see :func:`check_user_file`).

    The read itself is bounded too: a file that grows after the check is cut off and refused.
    """
    path = check_user_file(path, what, max_bytes)
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise ValueError(f"{what} {_shown(path)}: cannot read it ({exc.strerror or type(exc).__name__})") from None
    if len(data) > max_bytes:
        raise ValueError(f"{what} {_shown(path)}: more than {max_bytes / 2**20:g} MiB")
    return data


def read_user_text(path: str | os.PathLike, what: str, max_bytes: int = USER_TEXT_MAX_BYTES) -> str:
    """:func:`read_user_bytes` decoded as UTF-8 (a ValueError naming the file if it is not text)."""
    data = read_user_bytes(path, what, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} {_shown(path)}: not UTF-8 text (byte {exc.start})") from None


def _shown(path) -> str:
    """A path as one printable line: control characters (a newline in a name) escaped."""
    text = str(path)
    return text if text.isprintable() else text.encode("unicode_escape").decode("ascii")


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    A reader (or a crash) never sees a half-written file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600: give the file the mode open() would
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_mesh(path: str | os.PathLike, mesh) -> Path:
    """Write a ``meshio.Mesh`` to ``path`` (format from its suffix) through a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")  # meshio picks the format by suffix
    try:
        mesh.write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def atomic_write_text(path, text: str) -> Path:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def to_json(obj, indent: int | None = None) -> str:
    """JSON text of ``obj`` (numpy arrays and scalars allowed)."""
    return json.dumps(obj, indent=indent, default=_json_default, allow_nan=False)


def write_json(path, obj) -> Path:
    """Atomically write ``obj`` as indented JSON."""
    return atomic_write_text(path, to_json(obj, indent=2) + "\n")


def write_csv(path, header: list[str], rows) -> Path:
    """Atomically write a CSV table (``rows``: an iterable of sequences)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([f"{x:.10g}" if isinstance(x, float) else x for x in r])
    return atomic_write_text(path, buf.getvalue())


def provenance(command: str, inputs: dict, timings_s: dict | None = None, **extra) -> dict:
    """A provenance record: package and library versions, inputs, timings, time stamp."""
    rec = {
        "femgran_version": __version__,
        "command": command,
        "argv": sys.argv,
        "inputs": inputs,
        "timings_s": timings_s or {},
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "platform": platform.platform(),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    rec.update(extra)
    return rec


def _remove_stale_stages(out: Path, where: Path) -> None:
    """Delete staging (and replaced) folders of ``out`` in ``where`` whose process no longer runs."""
    for d in list(where.glob(f".{out.name}.stage-*")) + list(where.glob(f".{out.name}.old-*")):
        try:
            pid = int(d.name.split(".stage-" if ".stage-" in d.name else ".old-", 1)[1].split("-", 1)[0])
        except (ValueError, IndexError):
            continue
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            if d.is_symlink():
                d.unlink()
            else:
                shutil.rmtree(d, ignore_errors=True)
        except (PermissionError, OSError):
            pass  # alive (another user's) or unknowable: leave it


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _sha256(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _manifest(folder: Path) -> dict | None:
    """``{relative path: sha256}`` of the files femgran's provenance.json in ``folder`` says it wrote.

    None unless provenance.json is femgran's, with a ``sha256`` entry for each of its ``files``.
    """
    prov = folder / "provenance.json"
    try:
        if prov.is_symlink() or not prov.is_file() or prov.stat().st_size > USER_TEXT_MAX_BYTES:
            return None
        rec = json.loads(prov.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not (isinstance(rec, dict) and "femgran_version" in rec and isinstance(rec.get("files"), list)
            and isinstance(rec.get("sha256"), dict)):
        return None
    hashes = rec["sha256"]
    files = [f for f in rec["files"] if f != "provenance.json"]
    if not all(isinstance(f, str) and isinstance(hashes.get(f), str) for f in files):
        return None
    return {f: hashes[f] for f in files}


def _proven_files(folder: Path) -> tuple[set, list]:
    """(the files of ``folder`` femgran wrote and can prove it: listed, same content; the other files)."""
    manifest = _manifest(folder) or {}
    proven, foreign = set(), []
    for p in sorted(folder.rglob("*")):
        if p.is_dir() and not p.is_symlink():
            continue
        rel = str(p.relative_to(folder))
        if rel == "provenance.json" and manifest:
            proven.add(rel)
        elif rel in manifest and not p.is_symlink() and p.is_file() and _sha256(p) == manifest[rel]:
            proven.add(rel)
        else:
            foreign.append(rel)
    return proven, foreign


def is_femgran_output(folder: Path) -> bool:
    """Whether ``folder`` holds only files femgran wrote (a valid manifest, every file's hash matching)."""
    folder = Path(folder)
    return folder.is_dir() and _manifest(folder) is not None and not _proven_files(folder)[1]


#: Longest path the output folder may have (Linux's PATH_MAX less room for the files inside).
_OUT_PATH_MAX = 3800


def _resolve_out(out: Path, option: str) -> Path:
    """``out`` with a symbolic link at it followed (a dangling or looping link is refused)."""
    if len(os.fsencode(str(out))) > _OUT_PATH_MAX:
        raise ValueError(f"{option} is a path of {len(str(out))} characters: at most {_OUT_PATH_MAX}")
    for part in out.parts:
        if len(os.fsencode(part)) > 240:  # NAME_MAX 255, less the staging suffix
            raise ValueError(f"{option}: the name {_shown(part)[:40]}... has {len(part)} characters: at most 240")
    if out.is_symlink():
        try:
            target = out.resolve(strict=True)
        except (OSError, RuntimeError):
            raise ValueError(f"{option} {_shown(out)} is a symbolic link to nothing (dangling or a loop)") from None
        if not target.is_dir():
            raise ValueError(f"{option} {_shown(out)} links to {_shown(target)}, which is not a folder")
        return target
    return out


def check_output_folder(out: Path, option: str = "--out", force: bool = False) -> Path:
    """The folder a command will write for ``out`` (a link followed); a ValueError unless it may (before any work).

    ``out`` may be absent (its nearest existing parent must be writable), empty, or an earlier
    femgran output. femgran replaces or removes only the files it wrote and can prove it wrote
    (listed in that output's provenance.json with their SHA-256); any other file there stays. A
    non-empty folder without femgran's manifest, or with a listed file changed since, is refused
    unless ``force`` (then femgran's files are written beside the others, same names replaced).
    """
    if str(out) in ("", "."):
        raise ValueError(f"{option} must name a new or femgran-written folder, got {_shown(out)!r}")
    out = _resolve_out(Path(out), option)
    for a in [out, *out.parents]:
        if a.is_symlink() and not a.exists():
            raise ValueError(f"{option} {_shown(out)} is under {_shown(a)}, a symbolic link to nothing")
        if a.exists() and not a.is_dir():
            what = "is a file" if a == out else f"is under {_shown(a)}, which is a file"
            raise ValueError(f"{option} {_shown(out)} {what}: give a folder")
        if a.exists():
            break
    if out.is_dir() and any(out.iterdir()) and not force:
        manifest = _manifest(out)
        if manifest is None:
            raise ValueError(f"{option} {_shown(out)} is a folder that femgran did not write (no valid "
                             "provenance.json manifest): give a new or empty folder, or --force to write beside "
                             "its files")
        changed = [f for f in manifest if (out / f).is_file() and _sha256(out / f) != manifest[f]]
        if changed:
            raise ValueError(f"{option} {_shown(out)}: {_shown(changed[0])} was changed since femgran wrote it; "
                             "move it or give --force to replace it")
    base = _existing_ancestor(out)
    if not os.access(base, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {_shown(out)}: cannot write in {_shown(base)}")
    try:  # the permission bits can say yes where nothing can be created (/proc, a read-only mount for root)
        os.rmdir(tempfile.mkdtemp(prefix=".femgran-probe-", dir=base))
    except OSError as exc:
        raise ValueError(f"{option} {_shown(out)}: cannot create a folder in {_shown(base)} "
                         f"({exc.strerror or exc})") from None
    return out


def _existing_ancestor(out: Path) -> Path:
    """``out``'s parent if it exists, else its nearest existing ancestor (the same file system)."""
    return out.parent if out.parent.exists() else next(a for a in out.parents if a.exists())


def _add_manifest(stage: Path) -> list:
    """List the files of ``stage`` in its provenance.json (``files``, and ``sha256`` of each); returns them."""
    prov = stage / "provenance.json"
    rec = json.loads(prov.read_text()) if prov.is_file() else {"femgran_version": __version__}
    written = sorted(r for r in (str(f.relative_to(stage)) for f in stage.rglob("*") if f.is_file())
                     if r != "provenance.json")
    rec["files"] = sorted(set(written) | {"provenance.json"})
    rec["sha256"] = {f: _sha256(stage / f) for f in written}
    write_json(prov, rec)
    return rec["files"]


def _merge_into(stage: Path, out: Path, proven: set, foreign: list, force: bool) -> None:
    """Move ``stage``'s files into the existing ``out``: femgran's earlier files removed, the others kept.

    Each file is moved with one rename (a reader never sees it half-written); provenance.json goes
    last, so the folder's manifest always describes files that are there. ``proven``, ``foreign``:
    :func:`_proven_files` of ``out``.
    """
    new = sorted(str(f.relative_to(stage)) for f in stage.rglob("*") if f.is_file())
    clash = [f for f in new if f in foreign]
    if clash and not force:
        raise ValueError(f"--out {_shown(out)}: {_shown(clash[0])} is there and femgran did not write it: "
                         "move it or give --force to replace it")
    for rel in sorted(proven - set(new)):
        (out / rel).unlink(missing_ok=True)
    for rel in [f for f in new if f != "provenance.json"] + ["provenance.json"]:
        dest = out / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(stage / rel, dest)
    for d in sorted((p for p in out.rglob("*") if p.is_dir() and not p.is_symlink()), key=lambda p: -len(p.parts)):
        try:
            d.rmdir()  # folders left empty by removed femgran files (a user's empty folder goes too: it held nothing)
        except OSError:
            pass


@contextmanager
def staged_output(out: str | os.PathLike, option: str = "--out", force: bool = False):
    """Yield a staging folder; on success its files land in ``out``, on error it is deleted.

    The folder is checked first (:func:`check_output_folder`, before any work). A command that
    fails half-way (a solver error, Ctrl-C, SIGTERM) leaves ``out`` as it was and creates no
    folder: the stage lives in ``out``'s nearest existing ancestor, and missing parents are made
    only when the output is written. On success ``out`` holds this run's files, listed with their
    SHA-256 in its provenance.json; femgran's earlier files there are replaced (the whole folder
    in one rename when it holds nothing else), any other file is kept. A symbolic link at ``out``
    is followed: the folder it points to is written. The staging folder's name carries the process
    id; one left by a killed process (SIGKILL) is removed by the next run. Files and folders honour
    the umask.
    """
    out = check_output_folder(Path(out), option, force)
    base = _existing_ancestor(out)
    _remove_stale_stages(out, base)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.stage-{os.getpid()}-", dir=base))
    try:
        yield stage
        _add_manifest(stage)
        os.chmod(stage, 0o777 & ~_umask())
        if not out.exists():
            out.parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage, out)
            return
        proven, foreign = _proven_files(out)  # hashed once, now: the folder may have changed during the run
        if not foreign:  # only femgran's files (or none): swap the folder whole
            old = base / f".{out.name}.old-{os.getpid()}"
            os.replace(out, old)
            os.replace(stage, out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            _merge_into(stage, out, proven, foreign, force)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
