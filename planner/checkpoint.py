"""Checkpoints: a dict of tensors and plain values (nanoGPT style), written atomically with
``torch.save`` and read with ``torch.load(weights_only=True)``, so that a file carrying pickled code
is refused instead of run.

Keys: ``format``, ``format_version``, ``variant``, ``model_config``, ``data_config``, ``train_config``
(plain dicts), ``model_state`` (tensors), ``optimizer_state``, ``epoch``, ``metrics``, ``data_hash``
and ``versions`` (conplan, torch, git commit of the tree when known).
"""

from __future__ import annotations

import hashlib
import subprocess
from dataclasses import asdict
from importlib import metadata
from pathlib import Path

import torch

from sumo_scenarios.errors import DataError, require_file

SHIPPED_DIR = Path(__file__).resolve().parent / "checkpoints"
"""The released seed-0 checkpoint of each variant, ``<variant>.pt`` (made by ``make checkpoints``)."""
FORMAT = "conplan-planner"
FORMAT_VERSION = 1
REQUIRED_KEYS = ("format", "format_version", "variant", "model_config", "data_config", "model_state")


def versions() -> dict[str, str]:
    """Versions that produced a checkpoint: conplan, torch and the git commit (empty when unknown)."""
    try:
        conplan = metadata.version("conplan")
    except metadata.PackageNotFoundError:
        conplan = ""
    try:
        git = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                             text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        git = ""
    return {"conplan": conplan, "torch": str(torch.__version__), "git": git}


def planner_payload(model, variant: str, data_config, **extra) -> dict:
    """What a checkpoint of ``model`` (a ConstraintPlanner) holds: its weights and configuration,
    the variant, the data configuration and the versions, plus ``extra`` plain values."""
    return {"variant": variant, "model_config": asdict(model.config), "data_config": asdict(data_config),
            "model_state": model.state_dict(), "versions": versions(), **extra}


def save_checkpoint(path: str | Path, payload: dict) -> Path:
    """Write ``payload`` (tensors and plain values only) to ``path`` via a temporary sibling."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.partial")
    torch.save({"format": FORMAT, "format_version": FORMAT_VERSION, **payload}, tmp)
    tmp.replace(path)
    return path


def load_checkpoint(path: str | Path) -> dict:
    """Read a checkpoint with ``weights_only=True``; a DataError for anything else, pickled code included."""
    path = require_file(path, "planner checkpoint (.pt)")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # UnpicklingError for code, RuntimeError for a corrupt zip
        raise DataError(path, None, "a conplan planner checkpoint holding only tensors and plain values "
                                    "(loaded with weights_only=True; files that carry pickled code are refused)",
                        f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from exc
    if not isinstance(ck, dict) or ck.get("format") != FORMAT:
        raise DataError(path, "format", f"a {FORMAT!r} checkpoint", repr(ck.get("format") if isinstance(ck, dict) else type(ck)))
    if ck.get("format_version") != FORMAT_VERSION:
        raise DataError(path, "format_version", str(FORMAT_VERSION), repr(ck.get("format_version")))
    missing = [k for k in REQUIRED_KEYS if k not in ck]
    if missing:
        raise DataError(path, missing[0], "a checkpoint key", f"keys {sorted(ck)}")
    return ck


RELEASE_DROPPED_KEYS = ("optimizer_state",)
"""What a released checkpoint leaves out: only what resuming the training needs."""


def release_checkpoint(src: str | Path, dst: str | Path) -> Path:
    """Copy checkpoint ``src`` to ``dst`` without the optimiser state (a third of the size), keeping
    the weights, every configuration, the metrics and the versions."""
    ck = load_checkpoint(src)
    payload = {k: v for k, v in ck.items() if k not in RELEASE_DROPPED_KEYS and k not in ("format", "format_version")}
    return save_checkpoint(dst, payload)


def shipped_checkpoints() -> dict[str, Path]:
    """Variant -> released checkpoint, for the variants that have one."""
    from planner.variants import VARIANTS

    return {v: SHIPPED_DIR / f"{v}.pt" for v in VARIANTS if (SHIPPED_DIR / f"{v}.pt").is_file()}


def file_hash(path: str | Path) -> str:
    """Short sha256 of a checkpoint file, for episode results."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]
