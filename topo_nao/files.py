"""Files and names, for every package: writes that no reader sees half of
(:func:`write_atomic`, :func:`temporary_path`), the JSON form of results (:func:`jsonable`, :func:`json_default`,
:func:`write_json`), the names that may become file or directory names
(:func:`is_plain_name`, :func:`plain_name`) or be shown in a one-line message
(:func:`shown_path`), and what keeps a path from being read or written as a file
(:func:`not_a_file`, :func:`folder_problem`, :func:`check_out_file`)."""

from __future__ import annotations

import json
import math
import os
import re
import sys
from pathlib import Path
from typing import Any

from topo_nao.errors import OutputError, one_line

PLAIN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$")
"""A name that may become a file or directory name: letters, digits, '.', '_', '-', not
starting with '.' or '-', at most 64 characters (so never '..' or a path)."""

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


def not_a_file(path: Path, what: str = "file") -> str | None:
    """Why ``path`` cannot be read as a ``what`` (a file): ``"missing"`` or ``"is a directory,
    not a <what>"``; None where it is a file."""
    if is_file(path):
        return None
    try:
        return f"is a directory, not a {what}" if Path(path).is_dir() else "missing"
    except (OSError, ValueError):
        return "missing"


def folder_problem(folder: Path) -> str | None:
    """Why files cannot be written into ``folder`` (missing folders are made, as every
    command's output flag does): its nearest existing ancestor (itself, if it exists) is a
    file, is not writable, or refuses a file made in it (a hidden empty file, removed at once:
    permissions say nothing of ``/proc``, a read-only mount or a root user's view); None if
    files can be written there.

    Raises:
        OSError, ValueError: the path cannot even be looked at (a name too long, a NUL).
    """
    probe = Path(folder)
    while not probe.exists() and probe.parent != probe:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        return f"{shown_path(probe)} is a file, not a directory"
    if probe.exists() and not os.access(probe, os.W_OK | os.X_OK):
        return f"{shown_path(probe)} is not writable"
    if probe.exists():
        import tempfile

        try:
            fd, name = tempfile.mkstemp(prefix=".topo-nao-write-test-", dir=probe)
        except OSError as exc:
            return f"{shown_path(probe)} is not writable (a file made there was refused: {exc.strerror or exc})"
        os.close(fd)
        try:
            os.unlink(name)
        except OSError:
            pass
    return None


def check_out_file(path: Path, flag: str, suffixes=(), kind: str = "file") -> None:
    """Fail before any work if ``path`` cannot be written as a file: it is a directory, the
    folder it goes in cannot be made or written (:func:`folder_problem`), or its suffix is
    not one of ``suffixes`` (lowercase, e.g. ``(".png",)``; empty: any), which are the
    formats of a ``kind`` ("figure", "video"). An existing file is overwritten.

    Raises:
        OutputError: ``"<path>: <flag>: <problem>"`` (exit 2).
    """
    path = Path(path)
    shown = shown_path(path)
    try:
        problem = "is a directory; name a file" if path.is_dir() else folder_problem(path.parent)
    except (OSError, ValueError) as exc:  # e.g. a name too long for the file system
        problem = f"cannot be used: {getattr(exc, 'strerror', None) or exc}"
    suffix = path.suffix.lower()
    if problem is None and suffixes and suffix not in suffixes:
        problem = f"unknown {kind} format {suffix or '(no suffix)'!r}; one of {', '.join(suffixes)}"
    if problem is not None:
        raise OutputError(one_line(f"{shown}: {flag}: {problem}"))


def is_plain_name(name: object) -> bool:
    """Whether ``name`` is a str matching :data:`PLAIN_NAME` (and not ``.``/``..``-like)."""
    return isinstance(name, str) and bool(PLAIN_NAME.match(name)) and ".." not in name


def plain_name(text: str, fallback: str = "run") -> str:
    """``text`` made plain: other characters replaced by ``_``, cut to 64 characters."""
    out = re.sub(r"[^A-Za-z0-9._-]", "_", text).replace("..", "_")[:64].lstrip(".-")
    return out if is_plain_name(out) else fallback


def temporary_path(path: Path, suffix: str = "") -> Path:
    """The hidden file beside ``path`` that its content is written to before the rename that
    puts it in place: ``.<name>.tmp``, then ``suffix`` (for a writer that picks its format by
    the suffix: ``.v.mp4.tmp.mp4``)."""
    path = Path(path)
    return path.with_name(f".{path.name}.tmp{suffix}")


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename (atomic on POSIX)."""
    tmp = temporary_path(path)
    if isinstance(data, bytes):
        tmp.write_bytes(data)
    else:
        tmp.write_text(data, encoding="utf-8")
    os.replace(tmp, path)


def jsonable(x: Any) -> Any:
    """``x`` as plain JSON data: mappings (keys as str) and sequences recursively, numpy
    scalars as Python numbers and bools, non-finite floats as None (JSON has no NaN).
    numpy is not imported here: a process that never imported it holds no numpy scalar
    (the command line's light commands stay light)."""
    if isinstance(x, dict):
        return {k if isinstance(k, str) else str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    np = sys.modules.get("numpy")
    if isinstance(x, bool) or (np is not None and isinstance(x, np.bool_)):
        return bool(x)
    if np is not None and isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float) or (np is not None and isinstance(x, np.floating)):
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
