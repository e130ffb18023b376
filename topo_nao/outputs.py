"""Run and sweep directories, files written so that no reader sees half of one, and the
JSON form of results (:func:`jsonable`, :func:`json_default`, :func:`write_json`).

Directories are created exclusively (``mkdir`` without ``exist_ok``): two runs started in
the same second get ``<name>-<stamp>`` and ``<name>-<stamp>-2``. A name that is not a
plain name (a path separator, ``..``, a leading dot) cannot become a directory, so no
scenario or sweep can write outside its output root.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import threading
import traceback
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from topo_nao.errors import OutputError, one_line

PLAIN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
"""A name that may become a file or directory name: letters, digits, '.', '_', '-', not
starting with '.' or '-', at most 64 characters (so never '..' or a path)."""

MAX_SUFFIX = 10_000
"""Most ``-k`` suffixes tried for one timestamped name."""


def shown_path(path: object, limit: int = 120) -> str:
    """A path as a message shows it: one line, at most ``limit`` characters."""
    text = one_line(str(path))
    return text if len(text) <= limit else text[:limit - 3] + "..."


def is_file(path: Path) -> bool:
    """``path.is_file()``, False where the path cannot even be looked at (too long, ...)."""
    try:
        return Path(path).is_file()
    except (OSError, ValueError):
        return False


def is_plain_name(name: object) -> bool:
    """Whether ``name`` is a str matching :data:`PLAIN_NAME` (and not ``.``/``..``-like)."""
    return isinstance(name, str) and bool(PLAIN_NAME.match(name)) and ".." not in name


def plain_name(text: str, fallback: str = "run") -> str:
    """``text`` made plain: other characters replaced by ``_``, cut to 64 characters."""
    out = re.sub(r"[^A-Za-z0-9._-]", "_", text).replace("..", "_")[:64].lstrip(".-")
    return out if is_plain_name(out) else fallback


def check_out_dir(path: Path, flag: str = "--out") -> None:
    """Fail early (before anything is built or written) if ``path`` cannot be a directory
    to write into: it is a file, or its nearest existing ancestor is not a writable
    directory.

    Raises:
        OutputError: ``"<path>: <flag>: <problem>"``.
    """
    path = Path(path)
    shown = shown_path(path)
    try:
        if path.exists() and not path.is_dir():
            raise OutputError(f"{shown}: {flag}: exists and is not a directory")
        probe = path
        while not probe.exists():
            if probe.parent == probe:
                break
            probe = probe.parent
        if probe.exists() and not probe.is_dir():
            raise OutputError(f"{shown}: {flag}: {shown_path(probe)} is a file, not a directory")
        if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
            raise OutputError(f"{shown}: {flag}: {shown_path(probe)} is not writable")
    except (OSError, ValueError) as exc:  # e.g. a name too long for the file system
        raise OutputError(f"{shown}: {flag}: cannot be used: {getattr(exc, 'strerror', None) or exc}") from None


def make_dir(path: Path, flag: str = "--out") -> Path:
    """Create ``path`` (and its parents) if needed; an OSError becomes an OutputError."""
    path = Path(path)
    check_out_dir(path, flag)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".write-test-{os.getpid()}-{threading.get_ident()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"{shown_path(path)}: {flag}: cannot write: {exc.strerror or exc}") from None
    return path


def timestamped_dir(name: str, root: Path = Path("runs")) -> Path:
    """Create and return ``<root>/<name>-<YYYYmmdd-HHMMSS>`` (``-2``, ``-3``… if taken).

    The directory is created exclusively, so concurrent callers never share one.

    Raises:
        OutputError: ``name`` is not a plain name, or ``root`` cannot be written.
    """
    if not is_plain_name(name):
        raise OutputError(one_line(f"{name!r}: not a plain name (letters, digits, '.', '_', '-'); "
                                   "it cannot name a directory"))
    root = make_dir(Path(root), "output root")
    base = f"{name}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    for k in range(1, MAX_SUFFIX + 1):
        path = root / (base if k == 1 else f"{base}-{k}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(one_line(f"{path}: cannot create: {exc.strerror or exc}")) from None
        return path
    raise OutputError(f"{root / base}: {MAX_SUFFIX} directories of that name exist; choose --out")


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename (atomic on POSIX)."""
    tmp = path.with_name(f".{path.name}.tmp")
    if isinstance(data, bytes):
        tmp.write_bytes(data)
    else:
        tmp.write_text(data, encoding="utf-8")
    os.replace(tmp, path)


def jsonable(x: Any) -> Any:
    """``x`` as plain JSON data: mappings (keys as str) and sequences recursively, numpy
    scalars as Python numbers and bools, non-finite floats as None (JSON has no NaN)."""
    if isinstance(x, dict):
        return {k if isinstance(k, str) else str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    return x


def json_default(x: Any) -> Any:
    """``json.dumps(default=...)``: a numpy scalar as its Python value (anything else is
    an error, as without a default)."""
    if hasattr(x, "item"):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def write_json(path: Path, data: Any) -> None:
    """``data`` as indented JSON (numpy scalars as numbers), atomically."""
    write_atomic(path, json.dumps(data, indent=2, default=json_default) + "\n")


def write_error_log(out_dir: Path, exc: BaseException) -> Path | None:
    """Append ``exc``'s traceback to ``out_dir/error.log``; the log's path, or None if it
    cannot be written."""
    log = Path(out_dir) / "error.log"
    try:
        with open(log, "a", encoding="utf-8") as f:
            f.write(f"{datetime.now().isoformat(timespec='seconds')}\n")
            f.write("".join(traceback.format_exception(exc)))
    except OSError:
        return None
    return log


@contextmanager
def sigint_deferred():
    """While results are written, Ctrl-C (SIGINT) waits: it is raised as KeyboardInterrupt
    once the block is done, so a second Ctrl-C cannot leave half of the results. Only in
    the main thread (elsewhere the block runs as is)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if received:
        raise KeyboardInterrupt
