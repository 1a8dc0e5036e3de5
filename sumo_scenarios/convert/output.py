"""The last step of every converter: cut scenarios, measure the map's quality, and write the
recording directory with its ``quality.json`` atomically (all of it, or nothing).
"""

from __future__ import annotations

import shutil
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path

import pandas as pd

from sumo_scenarios.convert.quality import MapQuality, map_quality, write_quality
from sumo_scenarios.errors import DataError
from sumo_scenarios.extract import ExtractConfig, extract_scenarios, split_for_recording
from sumo_scenarios.log import validate_log
from sumo_scenarios.outdir import RECORDING_FILES, check_output_dir, replace_dir, staging_dir
from sumo_scenarios.recording import Recording, RecordingMeta, load_recording, write_recording
from sumo_scenarios.roadmap import load_roadmap

MAP_FILE = "map.net.xml"


@dataclass(frozen=True)
class ConversionReport:
    """What a conversion produced and how well its map fits the log (for the CLI to print)."""

    recording_id: str
    source: str
    split: str
    agents: int
    log_rows: int
    duration_s: float
    scenarios: int
    quality: MapQuality
    notes: tuple[str, ...] = field(default=())

    def format(self) -> str:
        lines = [
            f"recording {self.recording_id} ({self.source}, split {self.split}): {self.agents} agents, "
            f"{self.log_rows} log rows over {self.duration_s:.1f} s, {self.scenarios} scenarios",
            self.quality.format(),
            *self.notes,
        ]
        return "\n".join(lines)


@dataclass(frozen=True)
class ConversionResult:
    recording: Recording
    report: ConversionReport


def resolve_split(recording_id: str, split: str | None) -> str:
    """The split a caller asked for, else the stable one of the recording id."""
    return split if split is not None else split_for_recording(recording_id)


def write_converted(
    out_dir: str | Path,
    meta: RecordingMeta,
    log: pd.DataFrame,
    net_file: str | Path,
    *,
    source_file: str | Path,
    notes: tuple[str, ...] = (),
    lanelet_agreement: float | None = None,
    extract_config: ExtractConfig | None = None,
    inputs: Iterable[str | Path] = (),
    force: bool = False,
    signals: pd.DataFrame | None = None,
    additional_file: str | Path | None = None,
    require_scenarios: str | None = None,
) -> ConversionResult:
    """Write the recording ``out_dir`` from a converted log and net, with its scenarios and quality.

    ``signals`` is the traffic lights' log, if any (sumo_scenarios.signals), and ``additional_file``
    the SUMO additional file episodes load. With ``require_scenarios`` (what to change, for the
    message) a log without a single scenario is refused before anything is written.
    ``out_dir`` must be new, empty, or (with ``force``) a recording that conplan wrote, and must not
    hold ``source_file`` or ``inputs`` (outdir.check_output_dir). Everything is written into a hidden
    staging directory beside ``out_dir`` and renamed into place at the end, so that a failure leaves
    ``out_dir`` as it was.
    """
    out_dir = Path(out_dir)
    inputs = (source_file, *inputs)
    check_output_dir(out_dir, RECORDING_FILES, what="recording", inputs=inputs, force=force)
    clean = validate_log(log, source_file)
    roadmap = load_roadmap(net_file)
    scenarios = extract_scenarios(clean, roadmap, meta.id, meta.split, extract_config or ExtractConfig())
    if require_scenarios and not scenarios:
        span = float(clean["t"].max() - clean["t"].min())
        raise DataError(source_file, "scenarios", "at least one scenario in the recording",
                        f"none in {clean['agent_id'].nunique()} agents over {span:.1f} s; {require_scenarios}")
    quality = map_quality(roadmap, clean, lanelet_agreement)
    meta = replace(meta, map_file=MAP_FILE)
    staging = staging_dir(out_dir)
    try:
        staged = write_recording(staging / out_dir.name, meta, clean, net_file, scenarios, signals, additional_file)
        write_quality(quality, staged.root)
        check_output_dir(out_dir, RECORDING_FILES, what="recording", inputs=inputs, force=force)  # still so
        replace_dir(staged.root, out_dir)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    report = ConversionReport(
        recording_id=meta.id,
        source=meta.source,
        split=meta.split,
        agents=int(clean["agent_id"].nunique()),
        log_rows=len(clean),
        duration_s=float(clean["t"].max() - clean["t"].min()),
        scenarios=len(scenarios),
        quality=quality,
        notes=notes,
    )
    return ConversionResult(load_recording(out_dir), report)
