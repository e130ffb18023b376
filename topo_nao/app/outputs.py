"""Run and sweep directories: created exclusively, checked before anything is written,
an error log beside what was recorded, and result writes that a Ctrl-C cannot cut in half.

Directories are created exclusively (``mkdir`` without ``exist_ok``): two runs started in
the same second get ``<name>-<stamp>`` and ``<name>-<stamp>-2``. A name that is not a
plain name (a path separator, ``..``, a leading dot) cannot become a directory, so no
scenario or sweep can write outside its output root.
"""

from __future__ import annotations

import os
import threading
import traceback
from datetime import datetime
from pathlib import Path

from topo_nao.errors import OutputError, one_line
from topo_nao.files import folder_problem, is_run_name, shown_path

MAX_SUFFIX = 10_000
"""Most ``-k`` suffixes tried for one timestamped name."""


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
        problem = folder_problem(path)
        if problem is not None:
            raise OutputError(f"{shown}: {flag}: {problem}")
    except (OSError, ValueError) as exc:  # e.g. a name too long for the file system
        raise OutputError(f"{shown}: {flag}: cannot be used: {getattr(exc, 'strerror', None) or exc}") from None


SWEEP_MARK = "sweep.json"
"""The file that makes a directory a sweep's (its plan)."""


def holds_run(path: Path) -> bool:
    """Whether ``path`` holds a run's outputs (its metrics.json or scenario.yaml)."""
    return (Path(path) / "metrics.json").exists() or (Path(path) / "scenario.yaml").exists()


def check_run_out_dir(path: Path, flag: str = "--out") -> None:
    """:func:`check_out_dir`, and not a sweep's directory (a run's files there would mix
    with the sweep's)."""
    check_out_dir(path, flag)
    if (Path(path) / SWEEP_MARK).exists():
        raise OutputError(f"{shown_path(Path(path))}: {flag}: holds a sweep; choose another directory for a run")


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
    if not is_run_name(name):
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
