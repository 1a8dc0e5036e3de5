"""Scenario families: named builders that fill the cache, each with all its recordings.

A builder takes a cache root and writes ``<root>/<family>/<recording_id>/`` for each of its
recordings. ``build_families`` runs it in a hidden temporary root inside the cache and renames the
finished family into place, so that an interrupted build leaves nothing half-written.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from sumo_scenarios.catalog import cache_dir, list_recordings
from sumo_scenarios.errors import DataError
from sumo_scenarios.families_ind import build_ind
from sumo_scenarios.families_trafficjams import build_trafficjams
from sumo_scenarios.recording import Recording
from sumo_scenarios.tiny import build_tiny

FAMILIES: dict[str, Callable[[Path], list[Recording]]] = {
    "tiny": build_tiny,
    "ind": build_ind,
    "trafficjams": build_trafficjams,
}


def build_families(names: list[str] | None = None, cache: str | Path | None = None,
                   force: bool = False) -> list[Recording]:
    """Build the named families (all when None) into the cache and return their recordings.

    A family whose directory already holds recordings is kept as it is unless ``force``.
    """
    root = Path(cache) if cache is not None else cache_dir()
    names = sorted(FAMILIES) if names is None else list(names)
    unknown = [n for n in names if n not in FAMILIES]
    if unknown:
        raise DataError(None, "family", f"one of {', '.join(sorted(FAMILIES))}", ", ".join(unknown))
    out: list[Recording] = []
    for name in names:
        final = root / name
        if force or not list_recordings(root, name):
            _build_one(name, root, final)
        out += list_recordings(root, name)
    return out


def _build_one(name: str, root: Path, final: Path) -> None:
    root.mkdir(parents=True, exist_ok=True)
    tmp_root = Path(tempfile.mkdtemp(prefix=f".{name}.building.", dir=root))
    try:
        FAMILIES[name](tmp_root)
        built = tmp_root / name
        if not built.is_dir():
            raise DataError(built, None, f"the builder of family {name!r} to write its recordings here",
                            "no such directory")
        if final.exists():
            # Move the old build aside first: a rename onto a non-empty directory fails.
            old = tmp_root / f".{name}.old"
            final.replace(old)
        built.replace(final)
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)
