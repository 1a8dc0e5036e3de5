"""Authoring: a user's SUMO world (their net drawn in netedit, their ``.sumocfg``, their route and
additional files, their vehicle types and traffic lights) becomes a recording with scenarios.

SUMO simulates the demand (the user's routes, or random trips) and its floating-car data becomes the
log, with each vehicle's vType id; the traffic lights' switches become the signal log; the parts of
the additional and route files that shape traffic (traffic-light programs, vTypes, stops) are kept
for the episodes (sumo_scenarios.sumo_config). Scenarios are cut from the log as from any converted
dataset.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path

from sumo_scenarios.convert.output import ConversionResult, resolve_split, write_converted
from sumo_scenarios.errors import DataError, require_file
from sumo_scenarios.outdir import RECORDING_FILES, check_output_dir
from sumo_scenarios.record import random_trips, record_traffic
from sumo_scenarios.recording import RecordingMeta
from sumo_scenarios.sumo_config import kept_elements, write_additional

RANDOM_TRIP_PERIOD_S = 2.0
"""One random trip every this many seconds: light urban demand."""
STEP_S = 0.1
"""Authored logs are recorded at the bridge's step, whatever step length a configuration names."""
NO_SCENARIO_HINT = ("each scenario needs a vehicle that stays on the net for 9 s (1 s of history and an 8 s "
                    "episode), moves at least 10 m and has another vehicle within 30 m: simulate longer "
                    "(--duration), start later or warm up so that the net is full (--begin, --warmup), or add "
                    "demand (more routes, or --random-trips-options '--period 0.5')")


def author_recording(
    net_file: str | Path,
    out_dir: str | Path,
    *,
    duration_s: float,
    route_files: Sequence[str | Path] = (),
    additional_files: Sequence[str | Path] = (),
    random_demand: bool = False,
    random_trips_options: Sequence[str] = (),
    trip_period_s: float = RANDOM_TRIP_PERIOD_S,
    begin_s: float = 0.0,
    warmup_s: float = 0.0,
    seed: int = 0,
    family: str | None = None,
    split: str | None = None,
    force: bool = False,
) -> ConversionResult:
    """Simulate the demand on ``net_file`` from ``begin_s`` for ``warmup_s + duration_s`` and write the
    recording ``out_dir`` with the last ``duration_s`` of it (the warm-up fills the net first).

    Give either ``route_files`` or ``random_demand`` (randomTrips.py, with ``random_trips_options``
    passed through). The recording id is ``out_dir``'s name and its family ``family``, by default the
    name of the folder that holds it (the name a selection uses: ``--scenarios FAMILY:3``). A
    simulation that yields no scenario is refused, saying what to change.
    """
    net_file = require_file(Path(net_file).expanduser(), "SUMO net (.net.xml)").resolve()
    if bool(route_files) == bool(random_demand):
        raise DataError(net_file, "demand", "either route files or random trips (not both, not neither)")
    route_files = [require_file(Path(r).expanduser(), "SUMO route").resolve() for r in route_files]
    additional_files = [require_file(Path(a).expanduser(), "SUMO additional").resolve() for a in additional_files]
    for name, value, low in (("duration", duration_s, 0.0), ("warmup", warmup_s, None), ("begin", begin_s, None)):
        if not (value > low if low is not None else value >= 0):
            raise DataError(net_file, name, f"a {'positive' if low is not None else 'non-negative'} time in seconds",
                            repr(value))
    out_dir = Path(out_dir).expanduser()
    family = family or out_dir.resolve().parent.name
    inputs = (net_file, *route_files, *additional_files)
    check_output_dir(out_dir, RECORDING_FILES, what="recording", inputs=inputs, force=force)
    simulated_s = warmup_s + duration_s
    with tempfile.TemporaryDirectory(prefix="conplan-author-") as tmp:
        if random_demand:
            route_files = [random_trips(net_file, Path(tmp) / "random.rou.xml", duration_s=simulated_s,
                                        period_s=trip_period_s, seed=seed, extra=random_trips_options,
                                        begin_s=begin_s)]
        # The additional files' traffic-shaping part, not their outputs (which would be written into
        # the user's folders); the route files bring their own vTypes.
        own = kept_elements(additional_files)
        run_with = [write_additional(own, Path(tmp) / "user.add.xml")] if own else []
        traffic = record_traffic(net_file, route_files, duration_s=simulated_s, seed=seed, step_s=STEP_S,
                                 additional_files=run_with, begin_s=begin_s)
        log = traffic.log[traffic.log["t"] >= begin_s + warmup_s - 1e-9]
        if log.empty:
            raise DataError(net_file, "demand", "vehicles on the net after the warm-up",
                            f"none from t = {begin_s + warmup_s:g} s; {NO_SCENARIO_HINT}")
        kept = kept_elements([*route_files, *additional_files])
        additional = write_additional(kept, Path(tmp) / "additional.add.xml") if kept else None
        meta = RecordingMeta(
            id=out_dir.name, family=family, source=f"SUMO simulation of {net_file.name}",
            traffic="generated", frame_rate_hz=1.0 / STEP_S, map_file="map.net.xml", licence="as the user's net",
            split=resolve_split(out_dir.name, split),
            notes=f"authored with `conplan scenarios author`: traffic generated by SUMO from t = {begin_s:g} s "
                  f"({warmup_s:g} s of warm-up left out), not recorded",
        )
        return write_converted(out_dir, meta, log, net_file, source_file=net_file, inputs=inputs[1:], force=force,
                               signals=traffic.signals, additional_file=additional, require_scenarios=NO_SCENARIO_HINT)
