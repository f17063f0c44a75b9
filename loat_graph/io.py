"""Atomic file writes: a reader never sees a half-written file, a crash never corrupts an old one.
And the reading side: JSON, plain-tensor torch files, and the format check of a document."""

from __future__ import annotations

import gzip
import json
import logging
import os
import re
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: Temporary files of :func:`atomic_write`: ``.NAME.<pid>.<random>.tmp`` beside ``NAME``.
_TEMP = re.compile(r"\.(?P<name>.+)\.(?P<pid>[0-9]+)\.[A-Za-z0-9_]+\.tmp")


def _fsync_path(path: Path, directory: bool = False) -> None:
    """Flush a file's (or a folder's entries') data to the disk; a folder that cannot be opened
    or synced (some platforms and file systems) is skipped."""
    try:
        fd = os.open(path, os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0))
    except OSError:
        if directory:
            return
        raise
    try:
        os.fsync(fd)
    except OSError:
        if not directory:
            raise
    finally:
        os.close(fd)


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, flush it to the disk, then
    rename it over ``path`` (and flush the folder), so a crash or a kill at any moment leaves
    the old file or the new one, whole.

    The temporary file is ``.NAME.<pid>.<random>.tmp``; it is removed on an exception, and one
    left by a killed process is removed by :func:`clean_stale_temps`.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent
    )
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        _fsync_path(tmp_path)
        os.chmod(tmp_path, 0o644)
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    _fsync_path(path.parent, directory=True)
    return path


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    except OSError:
        return False
    return True


def clean_stale_temps(folder: str | Path) -> list[Path]:
    """Remove the temporary files that :func:`atomic_write` left in ``folder`` (not its
    subfolders) when its process was killed: ``.NAME.<pid>.<random>.tmp`` whose process no
    longer runs. Temporary files of running processes (this one included) and every other file
    are kept. Returns the removed paths (none for a missing folder)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    for p in sorted(folder.iterdir()):
        m = _TEMP.fullmatch(p.name)
        if m is None or not p.is_file():
            continue
        pid = int(m.group("pid"))
        if pid == os.getpid() or _alive(pid):
            continue
        p.unlink(missing_ok=True)
        removed.append(p)
        log.info("removed %s, a temporary file left by process %d", p, pid)
    return removed


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def atomic_write_json(path: str | Path, obj: Any, indent: int | None = 1) -> Path:
    """Write JSON atomically; a ``.gz`` suffix gzips it (deterministically, mtime 0)."""
    path = Path(path)
    text = json.dumps(obj, indent=indent, sort_keys=False)

    def write(tmp: Path) -> None:
        if path.suffix == ".gz":
            with (
                open(tmp, "wb") as raw,
                gzip.GzipFile(filename="", fileobj=raw, mode="wb", mtime=0) as f,
            ):
                f.write(text.encode("utf-8"))
        else:
            tmp.write_text(text + "\n", encoding="utf-8")

    return atomic_write(path, write)


def read_json(path: str | Path) -> Any:
    """Read JSON or gzipped JSON, naming the file on a parse error."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        if path.suffix == ".gz":
            with gzip.open(path, "rt", encoding="utf-8") as f:
                return json.load(f)
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, OSError, EOFError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc


def read_torch(path: Path, unreadable: Callable[[Exception], str]) -> Any:
    """``torch.load`` of ``path`` onto the CPU with ``weights_only=True`` (a file naming code, or
    any class, is refused, never run), torch's warnings about the pickle protocols of foreign
    files muted. A file torch cannot read is a ``ValueError`` whose message is
    ``unreadable(exc)``."""
    import torch

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a truncated or foreign file
        raise ValueError(unreadable(exc)) from None


def check_format(
    doc: Any, fmt: str, version: object, foreign: str, other_version: Callable[[Any], str]
) -> dict:
    """``doc`` when it is a dict whose ``format`` is ``fmt`` and ``version`` is ``version``;
    else a ``ValueError``: ``foreign`` (not a dict, or another format), or
    ``other_version(the version found)``."""
    if not isinstance(doc, dict) or doc.get("format") != fmt:
        raise ValueError(foreign)
    if doc.get("version") != version:
        raise ValueError(other_version(doc.get("version")))
    return doc


def array_digest(arr: Any) -> str:
    """The sha256 of an array's bytes (C order)."""
    import hashlib

    import numpy as np

    return hashlib.sha256(np.ascontiguousarray(arr).tobytes()).hexdigest()


def cached_array(
    path: Path,
    build: Callable[[], Any],
    shape: tuple[int, ...],
    dtype: Any,
    what: str,
    key: str = "array",
    checksum: bool = False,
) -> Any:
    """The array ``key`` of the ``.npz`` cache file ``path`` (read without pickle), else
    ``build()`` written there atomically. A file that cannot be read, or whose array differs in
    shape or dtype, holds a non-finite float, or (``checksum``: the file also stores the
    array's sha256) fails its checksum, is logged once as unusable, naming ``what`` and the
    file, and rebuilt; it is never used."""
    import numpy as np

    dtype = np.dtype(dtype)
    if path.exists():
        try:
            with np.load(path, allow_pickle=False) as doc:
                out = doc[key]
                sha = str(doc["sha256"]) if checksum else None
            if out.shape != tuple(shape) or out.dtype != dtype:
                raise ValueError("shape or type differs")
            if dtype.kind == "f" and not np.isfinite(out).all():
                raise ValueError("values are not finite")
            if checksum and array_digest(out) != sha:
                raise ValueError("checksum differs")
            return out
        except (OSError, ValueError, KeyError) as exc:
            log.warning("%s cache %s is unusable (%s); rebuilding it", what, path, exc)
    out = np.asarray(build(), dtype)
    extra = {"sha256": np.array(array_digest(out))} if checksum else {}
    path.parent.mkdir(parents=True, exist_ok=True)

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as f:
            np.savez(f, **{key: out}, **extra)

    atomic_write(path, write)
    return out
