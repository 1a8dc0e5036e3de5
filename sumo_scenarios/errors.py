"""One error type for bad input, so that every message names the file, the field and what was expected."""

from __future__ import annotations

from pathlib import Path


class DataError(ValueError):
    """Input that conplan cannot use: a missing file, a missing column, a value of the wrong kind."""

    def __init__(self, path: str | Path | None, field: str | None, expected: str, found: str = ""):
        self.path = str(path) if path is not None else None
        self.field = field
        self.expected = expected
        self.found = found
        parts = []
        if self.path:
            parts.append(self.path)
        if field:
            parts.append(f"field '{field}'")
        where = ": ".join(parts) if parts else "input"
        msg = f"{where}: expected {expected}"
        if found:
            msg += f", found {found}"
        super().__init__(msg)


def require_file(path: str | Path, what: str) -> Path:
    """Return `path` as a Path, or raise a DataError naming it when it is not an existing file."""
    p = Path(path)
    if not p.is_file():
        raise DataError(p, None, f"an existing {what} file", "no such file")
    return p
