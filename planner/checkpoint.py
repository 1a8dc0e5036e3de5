"""Checkpoints: a dict of tensors and plain values (nanoGPT style), written atomically with
``torch.save`` and read with ``torch.load(weights_only=True)``, so that a file carrying pickled code
is refused instead of run.

Keys: ``format``, ``format_version``, ``variant``, ``model_config``, ``data_config``, ``train_config``
(plain dicts), ``model_state`` (tensors), ``optimizer_state``, ``epoch``, ``metrics``, ``data_hash``
and ``versions`` (conplan, torch, git commit of the tree when known).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import types
import typing
from dataclasses import asdict
from pathlib import Path

import torch

from sumo_scenarios.errors import DataError, require_file
from sumo_scenarios.provenance import conplan_version, git_commit

SHIPPED_DIR = Path(__file__).resolve().parent / "checkpoints"
"""The released seed-0 checkpoint of each variant, ``<variant>.pt`` (made by ``make checkpoints``)."""
FORMAT = "conplan-planner"
FORMAT_VERSION = 1
REQUIRED_KEYS = ("format", "format_version", "variant", "model_config", "data_config", "model_state")


def versions() -> dict[str, str]:
    """Versions that produced a checkpoint: conplan, torch and the git commit (empty when unknown)."""
    return {"conplan": conplan_version(), "torch": str(torch.__version__), "git": git_commit()}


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
    check_contents(ck, path)
    return ck


def check_contents(ck: dict, path: Path) -> None:
    """Refuse a checkpoint whose contents the planner could not use, naming ``path`` and the field: an
    unknown variant; configurations whose keys are not fields of ModelConfig, DataConfig and TrainConfig
    (as they are now: fields with defaults may be absent) or whose values have the wrong type; weights
    that are not exactly the model's tensors by name, shape and dtype, or not finite."""
    from planner.dataset import DataConfig
    from planner.model import ConstraintPlanner, ModelConfig
    from planner.train import TrainConfig
    from planner.variants import VARIANTS

    if ck["variant"] not in VARIANTS:
        raise DataError(path, "variant", f"one of {', '.join(VARIANTS)}", repr(ck["variant"]))
    check_config(ck["model_config"], ModelConfig, path, "model_config")
    check_config(ck["data_config"], DataConfig, path, "data_config")
    if "train_config" in ck:
        check_config(ck["train_config"], TrainConfig, path, "train_config")
    try:
        config = ModelConfig.from_dict(ck["model_config"])
        DataConfig.from_dict(ck["data_config"])
    except ValueError as exc:  # a dataclass's own checks (__post_init__)
        raise DataError(path, "model_config/data_config", "configuration values the planner accepts", str(exc)) from exc
    state = ck["model_state"]
    if not isinstance(state, dict):
        raise DataError(path, "model_state", "a dict of tensors by name", type(state).__name__)
    with torch.device("meta"):  # shapes and dtypes only: no memory, no draw from torch's random state
        expected = ConstraintPlanner(config).state_dict()
    for name in sorted(set(state) - set(expected)):
        raise DataError(path, f"model_state.{name}", "only the weights of the model its model_config describes",
                        "a tensor the model does not have")
    for name, ref in expected.items():
        field = f"model_state.{name}"
        value = state.get(name)
        if not isinstance(value, torch.Tensor):
            raise DataError(path, field, f"a tensor of shape {tuple(ref.shape)}",
                            "missing" if value is None else type(value).__name__)
        if value.shape != ref.shape or value.dtype != ref.dtype:
            raise DataError(path, field, f"a {ref.dtype} tensor of shape {tuple(ref.shape)}",
                            f"a {value.dtype} tensor of shape {tuple(value.shape)}")
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise DataError(path, field, "finite weights", f"{int((~torch.isfinite(value)).sum())} NaN or infinite")


def check_config(value, cls: type, path: Path, field: str) -> None:
    """``value`` as the dict of dataclass ``cls``: its keys among the fields (absent ones keep their
    defaults; TrainConfig's, a record of the run, may be partial), each value of the field's type
    (nested dataclasses as dicts), numbers finite."""
    if not isinstance(value, dict):
        raise DataError(path, field, f"a dict of {cls.__name__}'s fields", type(value).__name__)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    for key, item in value.items():
        if key not in fields:
            raise DataError(path, f"{field}.{key}", f"a field of {cls.__name__} ({', '.join(fields)})", "an unknown key")
        _check_value(item, hints[key], path, f"{field}.{key}")


def _check_value(value, hint, path: Path, field: str) -> None:
    """``value`` of type ``hint``: a dataclass (as a dict), X | None, bool, int, float, str or a tuple."""
    if dataclasses.is_dataclass(hint):
        return check_config(value, hint, path, field)
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (types.UnionType, typing.Union):
        if value is None and type(None) in args:
            return None
        return _check_value(value, next(a for a in args if a is not type(None)), path, field)
    kinds = {bool: (bool,), int: (int,), float: (int, float), str: (str,)}.get(hint)
    if hint in (tuple, list) or typing.get_origin(hint) in (tuple, list):
        kinds = (tuple, list)
    if kinds is None:
        return None
    if not isinstance(value, kinds) or (isinstance(value, bool) and hint is not bool):
        raise DataError(path, field, f"a value of type {getattr(hint, '__name__', hint)}", repr(value)[:80])
    if isinstance(value, float) and not math.isfinite(value):
        raise DataError(path, field, "a finite number", repr(value))
    return None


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
