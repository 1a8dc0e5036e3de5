"""The scenario cache and how users name scenarios.

Layout: ``<cache>/<family>/<recording_id>/`` holds one recording directory (sumo_scenarios.recording).
The cache is ``$CONPLAN_CACHE``, else ``~/.cache/conplan``. A scenario is named by its id
(``RECORDING/EGO@START``), by a recording directory (its first scenario), or by ``PATH#SCENARIO_ID``;
a selection of many by ``FAMILY[:SPLIT][:N]`` items, scenario ids and recording directories,
comma-separated.
"""

from __future__ import annotations

import os
import random
from pathlib import Path

from sumo_scenarios.errors import DataError
from sumo_scenarios.recording import SPLITS, Recording, Scenario, load_recording

CACHE_ENV = "CONPLAN_CACHE"
SUBSET_SEED = 0
"""Seed of the shuffle that picks ``FAMILY:SPLIT:N`` subsets, fixed so a subset never changes."""
LIST_HINT = "run `conplan scenarios list` to see the scenarios in the cache"


def cache_dir() -> Path:
    """Where built scenario families live: ``$CONPLAN_CACHE``, else ``~/.cache/conplan``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "conplan"


def _visible_dirs(path: Path) -> list[Path]:
    """Sub-directories in name order, without the hidden ones (builds in progress start with '.')."""
    if not path.is_dir():
        return []
    return sorted(p for p in path.iterdir() if p.is_dir() and not p.name.startswith("."))


def list_recordings(cache: str | Path | None = None, family: str | None = None) -> list[Recording]:
    """The recordings in the cache (of one family, if given), by family then recording id."""
    root = Path(cache) if cache is not None else cache_dir()
    families = [root / family] if family is not None else _visible_dirs(root)
    return [load_recording(d) for fam in families for d in _visible_dirs(fam) if (d / "recording.json").is_file()]


def _not_found(ref: str, root: Path, why: str) -> DataError:
    return DataError(ref, None, f"a scenario id (RECORDING/EGO@START), a recording directory or "
                                f"PATH#SCENARIO_ID; {LIST_HINT}", f"{why} (cache {root})")


def _scenario_in(rec: Recording, scenario_id: str, ref: str, root: Path) -> tuple[Recording, Scenario]:
    for sc in rec.scenarios:
        if sc.id == scenario_id:
            return rec, sc
    raise _not_found(ref, root, f"recording {rec.root} has no scenario {scenario_id!r}")


def resolve_scenario(ref: str, cache: str | Path | None = None) -> tuple[Recording, Scenario]:
    """The recording and scenario that ``ref`` names: a scenario id, a recording id or directory (its
    first scenario), or ``PATH#SCENARIO_ID``; a DataError says how to list what exists."""
    root = Path(cache) if cache is not None else cache_dir()
    if "#" in ref:
        path, scenario_id = ref.split("#", 1)
        return _scenario_in(load_recording(path), scenario_id, ref, root)
    if (Path(ref) / "recording.json").is_file():
        rec = load_recording(ref)
        if not rec.scenarios:
            raise _not_found(ref, root, "a recording without scenarios")
        return rec, rec.scenarios[0]
    recording_id, sep, _ = ref.rpartition("/")
    if not sep or "@" not in ref:
        for fam in _visible_dirs(root):  # a recording id in the cache: its first scenario
            if (fam / ref / "recording.json").is_file():
                return resolve_scenario(str(fam / ref), cache)
        raise _not_found(ref, root, "neither a recording, a recording directory nor a scenario id")
    for fam in _visible_dirs(root):
        if (fam / recording_id / "recording.json").is_file():
            return _scenario_in(load_recording(fam / recording_id), ref, ref, root)
    raise _not_found(ref, root, f"no recording {recording_id!r} in the cache")


def _parse_item(item: str) -> tuple[str, str | None, int | None]:
    """``FAMILY[:SPLIT][:N]`` as (family, split or None, N or None)."""
    family, *rest = item.split(":")
    split = n = None
    if rest and rest[0] in SPLITS:
        split = rest.pop(0)
    if rest and rest[0].isdigit() and int(rest[0]) > 0:
        n = int(rest.pop(0))
    if not family or rest:
        raise DataError(item, None, f"FAMILY[:SPLIT][:N] with SPLIT one of {', '.join(SPLITS)} and N a positive "
                                    "count, or a scenario id (RECORDING/EGO@START)", repr(item))
    return family, split, n


def select_scenarios(selection: str, cache: str | Path | None = None) -> list[tuple[Recording, Scenario]]:
    """The scenarios a selection names, without duplicates, sorted by scenario id.

    Items, comma-separated: ``FAMILY`` (all its scenarios), ``FAMILY:SPLIT``, ``FAMILY:SPLIT:N`` or
    ``FAMILY:N`` (N of them, drawn by a fixed-seed shuffle so that a subset spreads over recordings),
    scenario ids (or ``PATH#SCENARIO_ID``), or a recording directory (all its scenarios). A family
    item that matches nothing raises a DataError.
    """
    root = Path(cache) if cache is not None else cache_dir()
    chosen: dict[str, tuple[Recording, Scenario]] = {}
    for item in (s.strip() for s in selection.split(",")):
        if not item:
            continue
        if "@" in item or "#" in item:
            rec, sc = resolve_scenario(item, root)
            chosen[sc.id] = (rec, sc)
            continue
        if (Path(item) / "recording.json").is_file():
            rec = load_recording(item)
            chosen.update((sc.id, (rec, sc)) for sc in rec.scenarios)
            continue
        family, split, n = _parse_item(item)
        pairs = sorted(((rec, sc) for rec in list_recordings(root, family) for sc in rec.scenarios
                        if split is None or sc.split == split), key=lambda p: p[1].id)
        if not pairs:
            what = f"family {family!r}" + (f" split {split!r}" if split else "")
            raise DataError(item, None, f"scenarios of a built family; {LIST_HINT}",
                            f"no scenario of {what} in cache {root}")
        if n is not None:
            random.Random(SUBSET_SEED).shuffle(pairs)
            pairs = pairs[:n]
        chosen.update((sc.id, (rec, sc)) for rec, sc in pairs)
    if not chosen:
        raise DataError(selection, None, f"at least one selection item; {LIST_HINT}", "an empty selection")
    return [chosen[k] for k in sorted(chosen)]


def summary(cache: str | Path | None = None) -> list[dict]:
    """One row per recording in the cache (family, recording, traffic, split, scenarios), for listing."""
    return [
        {"family": rec.meta.family, "recording": rec.meta.id, "traffic": rec.meta.traffic,
         "split": rec.meta.split, "scenarios": len(rec.scenarios)}
        for rec in list_recordings(cache)
    ]
