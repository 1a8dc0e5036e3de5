"""Output directories that conplan may write without destroying anything it did not write.

A command that writes a directory names the files it writes there (``own``, glob patterns). A target
is usable when it is absent, empty, or holds only such files; in the last case a command that would
replace them needs ``force``. A target holding anything else (a user's own files), a target that is a
file, and a target that holds one of the command's inputs are refused, with or without ``force``.
"""

from __future__ import annotations

import fnmatch
import shutil
import tempfile
from collections.abc import Collection, Iterable
from pathlib import Path

from sumo_scenarios.errors import DataError

RECORDING_FILES = ("recording.json", "log.parquet", "map.net.xml", "quality.json", "signals.parquet",
                   "additional.add.xml")
"""What a conversion (or ``scenarios author``) writes into a recording directory."""


def foreign_entries(path: Path, own: Collection[str]) -> list[str]:
    """Names of the entries of directory ``path`` that match none of the patterns ``own``."""
    return sorted(p.name for p in path.iterdir() if not any(fnmatch.fnmatchcase(p.name, pat) for pat in own))


def _is_within(inner: Path, outer: Path) -> bool:
    inner, outer = inner.resolve(), outer.resolve()
    return inner == outer or outer in inner.parents


def check_output_dir(path: str | Path, own: Collection[str], *, what: str, inputs: Iterable[str | Path] = (),
                     force: bool = False, replaces: bool = True) -> Path:
    """``path`` as a directory this command may write, else a DataError saying why.

    ``replaces``: the command replaces what is there (a recording), so that a target already holding
    conplan's files needs ``force``; a command that adds to its own files (a report) passes False.
    """
    path = Path(path)
    for item in inputs:
        if item is not None and _is_within(Path(item), path):
            raise DataError(path, None, f"a {what} directory that does not hold this command's inputs",
                            f"input {item} inside it")
    if path.exists() and not path.is_dir():
        raise DataError(path, None, f"a {what} directory", "an existing file")
    if not path.is_dir() or not any(path.iterdir()):
        return path
    foreign = foreign_entries(path, own)
    if foreign:
        more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
        raise DataError(path, None, f"a new or empty directory, or a {what} directory that conplan wrote "
                        "(conplan never replaces files it did not write)", f"{foreign[0]!r}{more} in it")
    if replaces and not force:
        raise DataError(path, None, f"a new or empty directory, or --force to replace the {what} in it",
                        f"a {what} already there")
    return path


def staging_dir(target: Path) -> Path:
    """A new hidden directory beside ``target``, to be renamed onto it by ``replace_dir``."""
    target.parent.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".staging", dir=target.parent))


def replace_dir(staged: Path, target: Path) -> None:
    """Rename the finished ``staged`` onto ``target``; an old ``target`` (already checked to hold only
    conplan's files) is moved aside first, since a rename onto a non-empty directory fails."""
    if not target.exists():
        staged.replace(target)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
    old.rmdir()
    target.replace(old)
    try:
        staged.replace(target)
    except BaseException:
        old.replace(target)
        raise
    shutil.rmtree(old, ignore_errors=True)
