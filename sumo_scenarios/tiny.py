"""The tiny scenario family, built by code from nothing in a few seconds: one 4-arm priority
intersection with generated SUMO traffic. Tests and the first demo use it.

The net: a junction ``C`` at the origin and four arms of ``ARM_LENGTH_M`` to nodes ``W, E, N, S``.
The main road (W-E) has two lanes per direction and priority over the side road (N-S, one lane).
Edge ``X2C`` leads from arm X into the junction and ``C2X`` out of it (``W2C``, ``C2E`` ...).

The traffic is deterministic (sigma 0, no speed deviation, fixed seed) and clean: no two boxes
overlap in any frame (checked in tests/sumo_scenarios/test_tiny.py).
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from sumo_scenarios.extract import ExtractConfig, extract_scenarios
from sumo_scenarios.netbuild import build_plain_net
from sumo_scenarios.record import record_log
from sumo_scenarios.recording import Recording, RecordingMeta, Scenario, write_recording
from sumo_scenarios.roadmap import RoadMap, load_roadmap

FAMILY = "tiny"
RECORDING_ID = "tiny-cross"
NET_FILE = "tiny-cross.net.xml"
ARM_LENGTH_M = 120.0
SPEED_LIMIT_MPS = 13.89  # 50 km/h, an urban intersection
MAIN_LANES = 2
SIDE_LANES = 1
DURATION_S = 60.0  # the last vehicle departs at 41 s and needs about 17 s to cross
SEED = 42
STEP_S = 0.1

ARMS = {"W": (-ARM_LENGTH_M, 0.0), "E": (ARM_LENGTH_M, 0.0), "N": (0.0, ARM_LENGTH_M), "S": (0.0, -ARM_LENGTH_M)}

VTYPES = (
    # sigma 0 and speedDev 0: every run drives identically; minGap 2.5 m keeps queues apart.
    {"id": "car", "vClass": "passenger", "length": "4.5", "width": "1.8", "minGap": "2.5", "accel": "2.6",
     "decel": "4.5", "sigma": "0", "speedDev": "0"},
    {"id": "truck", "vClass": "truck", "length": "7.5", "width": "2.4", "minGap": "3.0", "accel": "1.3",
     "decel": "4.0", "sigma": "0", "speedDev": "0"},
    {"id": "bus", "vClass": "bus", "length": "12.0", "width": "2.5", "minGap": "3.0", "accel": "1.2",
     "decel": "4.0", "sigma": "0", "speedDev": "0"},
)

@dataclass(frozen=True)
class Departure:
    """One vehicle of the tiny traffic: when, which movement ("WE": from arm W to arm E), which vType,
    where on its first edge (m from its start; None: the start) and on which lane ("best" or an index).
    """

    depart_s: float
    move: str
    vtype: str = "car"
    pos_m: float | None = None
    lane: str = "best"


# Main-road and side-road vehicles come in alternating bursts: under priority rules a side-road
# vehicle crosses only in a gap of both main directions, and a continuous main flow would hold it at
# the stop line for the whole recording. Every one of the 12 movements appears. v00 drives straight
# W->E with v01 35 m behind it on the same lane (the "vehicle behind the ego" case).
SCHEDULE = (
    Departure(0.0, "WE", pos_m=40.0, lane="0"),
    Departure(0.0, "WE", lane="0"),
    Departure(1.0, "EW"),
    Departure(2.0, "WN"),
    Departure(3.0, "ES"),
    Departure(4.0, "WS"),
    Departure(5.0, "EN", "truck"),
    Departure(6.0, "NS"),
    Departure(7.0, "SN"),
    Departure(8.0, "NE"),
    Departure(9.0, "SW", "truck"),
    Departure(10.0, "NW"),
    Departure(11.0, "SE"),
    Departure(18.0, "WE", "bus"),
    Departure(19.0, "EW"),
    Departure(20.0, "WN"),
    Departure(21.0, "EN"),
    Departure(24.0, "SN"),
    Departure(25.0, "NE"),
    Departure(26.0, "SW"),
    Departure(27.0, "NS"),
    Departure(40.0, "EW", "bus"),
    Departure(41.0, "WE"),
)

STRAIGHT_WITH_FOLLOWER = f"{RECORDING_ID}/v00_WE@1.0"
"""The scenario whose ego (v00) drives straight W->E through the junction with v01 behind it on its lane."""

EXTRACT = ExtractConfig(max_per_agent=1)
"""One scenario per vehicle: tiny is for quick tests and demos, not for coverage."""


def enters_junction(scenario: Scenario, roadmap: RoadMap) -> bool:
    """Whether the ego's goal (its pose at the end of the episode) is in or past the junction: on an
    internal lane (SUMO names those ':<node>_...') or an edge out of it (``C2X``).

    Tiny keeps only these; a window that ends in the queue before the stop line tests little.
    """
    x, y = scenario.goal_xy
    return any(lane.internal or lane.edge_id.startswith("C2") for lane in roadmap.lanes_near(x, y, 2.0))


def build_tiny_net(out_dir: str | Path) -> Path:
    """Write the tiny intersection's net into ``out_dir`` and return its path."""
    nodes = [{"id": "C", "x": 0.0, "y": 0.0, "type": "priority"}]
    nodes += [{"id": arm, "x": x, "y": y} for arm, (x, y) in ARMS.items()]
    edges = []
    for arm in ARMS:
        lanes, priority = (MAIN_LANES, 2) if arm in "WE" else (SIDE_LANES, 1)
        for a, b in ((arm, "C"), ("C", arm)):
            edges.append({"id": f"{a}2{b}", "from": a, "to": b, "numLanes": lanes, "priority": priority,
                          "speed": SPEED_LIMIT_MPS})
    # No turnarounds: nobody U-turns here, and they would clutter the map for the planner.
    return build_plain_net(nodes, edges, Path(out_dir) / NET_FILE, extra_args=["--no-turnarounds"])


def write_tiny_routes(path: str | Path) -> Path:
    """Write the tiny traffic (vTypes and SCHEDULE) as a SUMO route file."""
    root = ET.Element("routes")
    for vt in VTYPES:
        ET.SubElement(root, "vType", vt)
    for i, d in enumerate(SCHEDULE):
        attrs = {"id": f"v{i:02d}_{d.move}", "type": d.vtype, "depart": f"{d.depart_s:.1f}", "departLane": d.lane,
                 "departSpeed": "max", "departPos": "base" if d.pos_m is None else f"{d.pos_m:.1f}"}
        veh = ET.SubElement(root, "vehicle", attrs)
        ET.SubElement(veh, "route", {"edges": f"{d.move[0]}2C C2{d.move[1]}"})
    ET.indent(root)
    path = Path(path)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


def build_tiny(cache_root: str | Path) -> list[Recording]:
    """Build the tiny family into ``<cache_root>/tiny/tiny-cross/`` and return its recording."""
    with tempfile.TemporaryDirectory(prefix="conplan-tiny-") as tmp:
        net = build_tiny_net(tmp)
        routes = write_tiny_routes(Path(tmp) / "tiny-cross.rou.xml")
        log = record_log(net, [routes], duration_s=DURATION_S, seed=SEED, step_s=STEP_S)
        meta = RecordingMeta(
            id=RECORDING_ID, family=FAMILY, source="SUMO (generated by conplan.tiny)", traffic="generated",
            frame_rate_hz=1.0 / STEP_S, map_file=NET_FILE, licence="CC0 (generated)", split="test",
            notes=f"4-arm priority intersection, {len(SCHEDULE)} vehicles (cars, trucks, buses) in every direction",
        )
        roadmap = load_roadmap(net)
        scenarios = [sc for sc in extract_scenarios(log, roadmap, RECORDING_ID, meta.split, EXTRACT)
                     if enters_junction(sc, roadmap)]
        return [write_recording(Path(cache_root) / FAMILY / RECORDING_ID, meta, log, net, scenarios)]
