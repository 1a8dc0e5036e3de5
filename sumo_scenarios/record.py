"""Recording a conplan log with SUMO: run ``sumo`` headless with FCD output and convert the FCD
(front bumper, navigational degrees, vType ids) into the log format (box centre, radians, kinds, sizes),
and the traffic lights' switches into a signal log (sumo_scenarios.signals).

Also a thin wrapper around SUMO's ``randomTrips.py`` to generate route files for a net.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.errors import DataError, require_file
from sumo_scenarios.log import validate_log
from sumo_scenarios.netbuild import run_sumo_program
from sumo_scenarios.signals import tls_switches_to_signals
from sumo_scenarios.sumo_frame import front_to_centre, sumo_angle_to_heading

SUMO_TIMEOUT_S = 600.0
RANDOM_TRIPS_TIMEOUT_S = 300.0

VCLASS_KIND: dict[str, str] = {
    **dict.fromkeys(("passenger", "private", "taxi", "evehicle", "emergency", "authority", "army", "vip",
                     "hov", "custom1", "custom2"), "car"),
    **dict.fromkeys(("truck", "trailer", "delivery"), "truck"),
    **dict.fromkeys(("bus", "coach"), "bus"),
    **dict.fromkeys(("motorcycle", "moped"), "motorcycle"),
    **dict.fromkeys(("bicycle", "scooter"), "bicycle"),
    **dict.fromkeys(("pedestrian", "wheelchair"), "pedestrian"),
}
"""conplan kind of each road vClass that SUMO knows (rail, ships and the like have no kind)."""

SUMO_DEFAULT_SIZE_M: dict[str, tuple[float, float]] = {
    # (length, width) of SUMO 1.28's vClass defaults, as its vehicletype API reports them.
    **dict.fromkeys(("passenger", "private", "taxi", "evehicle", "authority", "army", "vip", "hov",
                     "custom1", "custom2"), (5.0, 1.8)),
    "emergency": (6.5, 2.16),
    "delivery": (6.5, 2.16),
    "truck": (7.1, 2.4),
    "trailer": (16.5, 2.55),
    "bus": (12.0, 2.5),
    "coach": (14.0, 2.6),
    "motorcycle": (2.2, 0.9),
    "moped": (2.1, 0.78),
    "bicycle": (1.6, 0.65),
    "scooter": (1.2, 0.5),
    "wheelchair": (1.2, 0.72),
    # SUMO's own pedestrian is 0.215 m x 0.478 m (a body seen from above); a walking person sweeps
    # about half a metre each way, which is what the collision checks should see.
    "pedestrian": (0.5, 0.5),
}

BUILTIN_VTYPE_VCLASS = {
    "DEFAULT_VEHTYPE": "passenger",
    "DEFAULT_PEDTYPE": "pedestrian",
    "DEFAULT_BIKETYPE": "bicycle",
    "DEFAULT_TAXITYPE": "taxi",
}
"""vTypes that SUMO defines without a route file saying so."""

_DEMAND_TAGS = ("vehicle", "trip", "flow", "person", "personFlow")

FCD_ATTRIBUTES = "x,y,angle,type,speed,vehicle"
"""``vehicle`` tells a person riding in a vehicle (skipped: the vehicle is already in the log)."""


def _positive(value: str | None, path: Path, field: str) -> float | None:
    if value is None:
        return None
    try:
        v = float(value)
    except ValueError:
        v = float("nan")
    if not v > 0:
        raise DataError(path, field, "a positive size in metres", repr(value))
    return v


TRUCK_LENGTH_M = 7.0
"""A vType without a vClass that is at least this long is a truck (a bus when its id says so): SUMO
would drive it as a passenger car, but it is no car for the collision checks or the tables."""
_KIND_WORDS = (("bus", "bus"), ("coach", "bus"), ("truck", "truck"), ("lorry", "truck"), ("trailer", "truck"),
               ("delivery", "truck"), ("moto", "motorcycle"), ("moped", "motorcycle"), ("bike", "bicycle"),
               ("bicycle", "bicycle"), ("ped", "pedestrian"))
"""Words in a vType's id that name its kind, when it has no vClass (``truck/trailer``, ``bus``)."""


def kind_without_vclass(type_id: str, length_m: float | None) -> str:
    """The kind of a vType that names no vClass: from a word of its id, else its length (a truck at
    TRUCK_LENGTH_M or more), else a car (SUMO's default class)."""
    lowered = type_id.lower()
    for word, kind in _KIND_WORDS:
        if word in lowered:
            return kind
    return "truck" if length_m is not None and length_m >= TRUCK_LENGTH_M else "car"


def read_vtypes(files: Iterable[str | Path]) -> dict[str, tuple[str, float, float]]:
    """``{vtype_id: (kind, length_m, width_m)}`` of the vTypes in route/additional files, plus
    SUMO's built-in types; unset sizes take SUMO's default for the vClass. The kind comes from the
    vClass, or, where a vType has none, from its id and size (kind_without_vclass).
    """
    found: dict[str, tuple[str, str | None, str | None, Path]] = {
        tid: (vclass, None, None, Path("<SUMO built-in>")) for tid, vclass in BUILTIN_VTYPE_VCLASS.items()
    }
    for f in files:
        path = require_file(f, "SUMO route or additional file")
        try:
            for _, el in ET.iterparse(path, events=("end",)):
                if el.tag == "vType":
                    tid = el.get("id")
                    if not tid:
                        raise DataError(path, "vType.id", "an id on every vType", "none")
                    found[tid] = (el.get("vClass"), el.get("length"), el.get("width"), path)
                elif el.tag in _DEMAND_TAGS:
                    el.clear()  # route files can hold many vehicles: keep only the vTypes in memory
        except ET.ParseError as exc:
            raise DataError(path, None, "well-formed XML", str(exc)) from exc
    out = {}
    for tid, (vclass, length, width, path) in found.items():
        if vclass is not None and vclass not in VCLASS_KIND:
            raise DataError(path, f"vType {tid}.vClass", f"a road class ({', '.join(sorted(VCLASS_KIND))})",
                            repr(vclass))
        default_l, default_w = SUMO_DEFAULT_SIZE_M[vclass or "passenger"]
        length_m = _positive(length, path, f"vType {tid}.length")
        out[tid] = (
            VCLASS_KIND[vclass] if vclass is not None else kind_without_vclass(tid, length_m),
            length_m or default_l,
            _positive(width, path, f"vType {tid}.width") or default_w,
        )
    return out


def sumo_command(
    net_file: str | Path,
    route_files: Sequence[str | Path],
    fcd_file: str | Path,
    *,
    duration_s: float,
    seed: int,
    step_s: float = 0.1,
    additional_files: Sequence[str | Path] = (),
    extra_args: Sequence[str] = (),
    begin_s: float = 0.0,
) -> list[str]:
    """The argument list (without the program) of a headless, deterministic recording run from
    ``begin_s`` for ``duration_s``."""
    args = ["--net-file", str(net_file), "--route-files", ",".join(map(str, route_files))]
    if additional_files:
        args += ["--additional-files", ",".join(map(str, additional_files))]
    args += [
        "--begin", f"{begin_s:g}", "--end", f"{begin_s + duration_s:g}", "--step-length", f"{step_s:g}",
        "--seed", str(int(seed)),
        "--fcd-output", str(fcd_file), "--fcd-output.attributes", FCD_ATTRIBUTES,
        "--precision", "3",  # mm positions: SUMO's default of cm is coarse for overlap checks
        "--collision.action", "warn", "--collision.check-junctions",
        "--time-to-teleport", "-1",  # a stuck vehicle stays stuck instead of jumping ahead
        "--no-step-log", "--duration-log.disable",
    ]
    return [*args, *map(str, extra_args)]


def fcd_to_log(fcd_file: str | Path, vtypes: dict[str, tuple[str, float, float]], step_s: float) -> pd.DataFrame:
    """Convert an FCD file into a validated log (streamed: one time step in memory at a time)."""
    fcd_file = require_file(fcd_file, "SUMO FCD output")
    cols: dict[str, list] = {k: [] for k in ("t", "agent_id", "type", "x", "y", "angle", "speed")}
    try:
        for _, el in ET.iterparse(fcd_file, events=("end",)):
            if el.tag != "timestep":
                continue
            t = float(el.get("time"))
            for agent in el:
                if agent.tag == "vehicle":
                    default_type = "DEFAULT_VEHTYPE"
                elif agent.tag == "person" and not agent.get("vehicle"):
                    default_type = "DEFAULT_PEDTYPE"
                else:  # containers, and persons riding inside a vehicle
                    continue
                cols["t"].append(t)
                cols["agent_id"].append(agent.get("id"))
                cols["type"].append(agent.get("type", default_type))
                for key in ("x", "y", "angle", "speed"):
                    cols[key].append(float(agent.get(key)))
            el.clear()
    except ET.ParseError as exc:
        raise DataError(fcd_file, None, "well-formed FCD XML", str(exc)) from exc
    if not cols["t"]:
        raise DataError(fcd_file, "timestep", "at least one vehicle or person in the FCD output", "none")
    unknown = sorted(set(cols["type"]) - set(vtypes))
    if unknown:
        raise DataError(fcd_file, "type", "vTypes defined in the route or additional files", f"{unknown}")
    types = cols["type"]
    kind = [vtypes[v][0] for v in types]
    length = np.array([vtypes[v][1] for v in types])
    width = np.array([vtypes[v][2] for v in types])
    heading = sumo_angle_to_heading(np.array(cols["angle"]))
    x, y = front_to_centre(np.array(cols["x"]), np.array(cols["y"]), heading, length)
    t = np.array(cols["t"])
    frame = np.round(t / step_s).astype("int64")
    df = pd.DataFrame({
        "frame": frame, "t": np.round(frame * step_s, 6), "agent_id": cols["agent_id"], "kind": kind,
        "x": x, "y": y, "heading": heading, "speed": np.array(cols["speed"]), "length": length, "width": width,
        "vtype": types,
    })
    return validate_log(df, fcd_file)


@dataclass(frozen=True)
class RecordedTraffic:
    """What a recording run gives: the log, and the signal log (None when the net has no traffic light)."""

    log: pd.DataFrame
    signals: pd.DataFrame | None


def record_traffic(
    net_file: str | Path,
    route_files: Sequence[str | Path],
    *,
    duration_s: float,
    seed: int,
    step_s: float = 0.1,
    additional_files: Sequence[str | Path] = (),
    extra_args: Sequence[str] = (),
    begin_s: float = 0.0,
) -> RecordedTraffic:
    """Simulate ``route_files`` on ``net_file`` from ``begin_s`` for ``duration_s``: the traffic as a
    log and every switch of the traffic lights as a signal log.

    Deterministic under ``seed``. Sizes and kinds come from the vTypes of the route and additional
    files (SUMO's vClass defaults where a size is not given).
    """
    net_file = require_file(net_file, "SUMO net (.net.xml)")
    route_files = [require_file(r, "SUMO route file") for r in route_files]
    vtypes = read_vtypes([*route_files, *additional_files])
    with tempfile.TemporaryDirectory(prefix="conplan-record-") as tmp:
        fcd, switches = Path(tmp) / "fcd.xml", Path(tmp) / "tls.xml"
        lights = Path(tmp) / "tls.add.xml"
        lights.write_text(f'<additional><timedEvent type="SaveTLSSwitchStates" dest="{switches}"/></additional>\n')
        run_sumo_program("sumo", sumo_command(net_file, route_files, fcd, duration_s=duration_s, seed=seed,
                                              step_s=step_s, additional_files=[*additional_files, lights],
                                              extra_args=extra_args, begin_s=begin_s), timeout_s=SUMO_TIMEOUT_S)
        log = fcd_to_log(fcd, vtypes, step_s)
        signals = tls_switches_to_signals(switches) if switches.is_file() else None
        return RecordedTraffic(log, signals if signals is not None and len(signals) else None)


def record_log(net_file: str | Path, route_files: Sequence[str | Path], **options) -> pd.DataFrame:
    """The log of ``record_traffic`` (for callers that keep no signal log)."""
    return record_traffic(net_file, route_files, **options).log


def random_trips(
    net_file: str | Path,
    out_routes: str | Path,
    *,
    duration_s: float,
    period_s: float,
    seed: int,
    vclass: str = "passenger",
    extra: Sequence[str] = (),
    begin_s: float = 0.0,
) -> Path:
    """Routes of random trips on ``net_file`` (SUMO's randomTrips.py, routed by duarouter), one
    vehicle of ``vclass`` every ``period_s`` from ``begin_s`` for ``duration_s``; written atomically to
    ``out_routes``. ``extra`` options go to randomTrips.py after these, so that they override them
    (``--fringe-factor 10``, ``--period 0.5``, ``--vehicle-class truck``).
    """
    import sumo  # the eclipse-sumo package: where SUMO's tools live

    net_file = require_file(net_file, "SUMO net (.net.xml)").resolve()  # randomTrips runs elsewhere
    out_routes = Path(out_routes)
    script = Path(sumo.SUMO_HOME) / "tools" / "randomTrips.py"
    out_routes.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="conplan-trips-", dir=out_routes.parent) as tmp:
        routes = Path(tmp) / "routes.rou.xml"
        cmd = [sys.executable, str(script), "--net-file", str(net_file),
               "--output-trip-file", str(Path(tmp) / "trips.xml"), "--route-file", str(routes),
               "--begin", f"{begin_s:g}", "--end", f"{begin_s + duration_s:g}", "--period", f"{period_s:g}",
               "--seed", str(int(seed)), "--vehicle-class", vclass, "--vclass", vclass, *map(str, extra)]
        env = {**os.environ, "SUMO_HOME": str(sumo.SUMO_HOME)}
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp,
                              timeout=RANDOM_TRIPS_TIMEOUT_S)
        if proc.returncode != 0 or not routes.is_file():
            tail = " | ".join((proc.stdout + proc.stderr).strip().splitlines()[-10:])
            raise DataError(net_file, None, "a net on which randomTrips.py finds routes",
                            f"exit status {proc.returncode}: {tail}")
        demand = sum(1 for _, el in ET.iterparse(routes, events=("end",)) if el.tag in _DEMAND_TAGS)
        if demand == 0:
            raise DataError(net_file, None, f"at least one routable {vclass} trip from randomTrips.py",
                            "none (try extra options such as --allow-fringe, or a larger duration)")
        routes.replace(out_routes)
    return out_routes
