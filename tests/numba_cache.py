"""A numba cache seeded from the in-tree one (``__pycache__``) with some modules' kernels
left out: a "first run" that compiles a few kernels instead of every one."""

from __future__ import annotations

import shutil
from pathlib import Path

import topo_nao

PACKAGE = Path(topo_nao.__file__).resolve().parent


def seed_cache_without(cache: Path, left_out: tuple[str, ...]) -> None:
    """Copy every kernel topo_nao has in numba's in-tree cache (``__pycache__``) except those
    of the modules ``left_out`` (file stems: ``"skeleton"``, ``"head_limit"``) into
    ``cache``, where numba looks with ``NUMBA_CACHE_DIR`` (``<folder>_<sha1 of the folder>``
    per source folder, numba's ``get_suitable_cache_subpath``)."""
    from numba.core.caching import _CacheLocator

    for index in PACKAGE.rglob("__pycache__/*.nbi"):
        if index.name.split(".")[0] in left_out:
            continue
        target = Path(cache) / _CacheLocator.get_suitable_cache_subpath(str(index.parent.parent / "x.py"))
        target.mkdir(parents=True, exist_ok=True)
        for file in index.parent.glob(index.name.removesuffix(".nbi") + ".*"):
            shutil.copy2(file, target / file.name)
