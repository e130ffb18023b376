"""Run and sweep directories, and files written so that no reader sees half of one."""

from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path


def timestamped_dir(name: str, root: Path = Path("runs")) -> Path:
    """``<root>/<name>-<YYYYmmdd-HHMMSS>``, with a ``-2``, ``-3``… suffix if taken (not created)."""
    base = root / f"{name}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = base.with_name(f"{base.name}-{k}")
    return path


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and a rename (atomic on POSIX)."""
    tmp = path.with_name(f".{path.name}.tmp")
    if isinstance(data, bytes):
        tmp.write_bytes(data)
    else:
        tmp.write_text(data)
    os.replace(tmp, path)
