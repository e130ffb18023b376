"""Files and names, for every package: writes that no reader sees half of
(:func:`write_atomic`, :func:`temporary_path`), the JSON form of results (:func:`jsonable`, :func:`json_default`,
:func:`write_json`), the names that may become file or directory names
(:func:`is_plain_name`, :func:`run_name`) or be shown in a one-line message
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


_BEYOND_ASCII = r"[^\x00-\xa0\u1680\u180e\u2000-\u200f\u2028-\u202f\u205f-\u206f\u3000\ufeff]"
"""A character beyond ASCII that is not a space, a control or a format character: the letters
of other scripts (``ä``, ``拥``) and their marks and signs. Written so that Python's ``re``,
pydantic's regex engine and JSON Schema's ECMA-262 read it alike (no ``\\p{L}``)."""

RUN_NAME = re.compile(rf"^(?:[A-Za-z0-9]|{_BEYOND_ASCII})(?:[A-Za-z0-9_-]|{_BEYOND_ASCII}|"
                      rf"\.(?:[A-Za-z0-9_-]|{_BEYOND_ASCII}|$))*$")
"""A run's or sweep's name (:func:`is_run_name`): :data:`PLAIN_NAME`'s rule with any
character of :data:`_BEYOND_ASCII` where it takes a letter or digit."""


def is_run_name(name: object) -> bool:
    """Whether ``name`` may name a run's or a sweep's directory: a plain name
    (:func:`is_plain_name`) that may also hold characters beyond ASCII but spaces
    (``hält-ü``, ``拥抱``), at most 64 characters, no ``..``."""
    return (isinstance(name, str) and len(name) <= 64 and RUN_NAME.fullmatch(name) is not None
            and not any("\ud800" <= ch <= "\udfff" for ch in name))  # a file name's undecodable bytes


def run_name(text: str, fallback: str = "run") -> str:
    """``text`` (a file's stem) made a run name (:func:`is_run_name`): its letters and digits
    of any script kept (NFC), other characters (spaces, punctuation of ASCII) replaced by
    ``_``, cut to 64 characters (ASCII text: only letters, digits, ``.``, ``_`` and ``-`` kept). ``fallback`` when
    nothing is left."""
    import unicodedata  # noqa: PLC0415

    text = unicodedata.normalize("NFC", text)
    out = "".join(ch if RUN_NAME.fullmatch(f"a{ch}") and not "\ud800" <= ch <= "\udfff" else "_"
                  for ch in text).replace("..", "_")[:64].lstrip(".-")
    return out if is_run_name(out) else fallback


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


RUN_OUTPUTS = ("scenario.yaml", "metrics.json", "timeseries.csv", "joints.csv", "recording.rrd", "error.log",
               "variants", "figure.png", "video.mp4")
"""What topo-nao writes into a run directory: a run's files (``variants`` a folder of runs),
``error.log`` beside a failed run, and the default outputs of ``plot`` and ``render``."""

DERIVED_OUTPUTS = ("trajectory-*.json", "trajectory-*.csv")
"""The default outputs of ``export`` in a run directory (one per robot), made from its run."""


def replace_previous_run(path: Path) -> list[str]:
    """Remove what an earlier run left in ``path`` (:data:`RUN_OUTPUTS` and
    :data:`DERIVED_OUTPUTS` only, nothing else),
    so that a run written there is not mixed with the files of the one before it (a
    recording, variants, an error.log or a figure the new run does not write; ``run_scenario``,
    ``Simulation.finish`` and a sweep's backends, before a run starts, call it). Returns the
    names removed.

    Raises:
        OutputError: one of them cannot be removed.
    """
    import shutil  # noqa: PLC0415

    removed = []
    derived = sorted(p.name for pattern in DERIVED_OUTPUTS for p in Path(path).glob(pattern))
    for name in (*RUN_OUTPUTS, *derived):
        target = Path(path) / name
        try:
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            elif target.exists() or target.is_symlink():
                target.unlink()
            else:
                continue
        except OSError as exc:
            raise OutputError(f"{shown_path(target)}: cannot remove the previous run's file: "
                              f"{exc.strerror or exc}") from None
        removed.append(name)
    return removed
