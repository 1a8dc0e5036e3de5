"""A SUMO user's own configuration: what a ``.sumocfg`` names (net, routes, additional files, begin,
end, step length), and the parts of their additional and route files that an episode needs again.

Paths in a configuration are relative to the configuration's folder, as SUMO reads them. Of the
additional and route files, an episode loads what shapes the traffic (traffic-light programs, vehicle
types and their distributions, stops, rerouters, speed signs), never what writes output files
(detectors, edge data, timed events): those would write files wherever an episode runs.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from sumo_scenarios.errors import DataError, require_file

KEPT_ELEMENTS = ("tlLogic", "WAUT", "wautJunction", "vType", "vTypeDistribution", "busStop", "trainStop",
                 "containerStop", "parkingArea", "chargingStation", "rerouter", "variableSpeedSign")
"""Elements of additional and route files that episodes load again (everything that is not output)."""
ADDITIONAL_FILE = "additional.add.xml"
"""Where a recording keeps them."""


@dataclass(frozen=True)
class SumoConfig:
    """What a ``.sumocfg`` says, with absolute paths; ``end_s`` None when it gives no end."""

    path: Path
    net_file: Path
    route_files: tuple[Path, ...] = ()
    additional_files: tuple[Path, ...] = ()
    begin_s: float = 0.0
    end_s: float | None = None
    step_s: float | None = None


def _value(root: ET.Element, section: str, option: str) -> str | None:
    el = root.find(f"{section}/{option}")
    return None if el is None else el.get("value")


def _files(text: str | None, folder: Path, path: Path, option: str) -> tuple[Path, ...]:
    if not text:
        return ()
    names = [n for n in text.replace(",", " ").split() if n]
    return tuple(require_file(folder / n if not Path(n).is_absolute() else Path(n), f"{option} of {path.name}")
                 for n in names)


def _seconds(text: str | None, path: Path, option: str) -> float | None:
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise DataError(path, option, "a time in seconds", repr(text)) from None


def read_sumo_config(path: str | Path) -> SumoConfig:
    """The net, routes, additional files, begin, end and step length of a ``.sumocfg``."""
    path = require_file(Path(path).expanduser(), "SUMO configuration (.sumocfg)").resolve()
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise DataError(path, None, "well-formed XML", str(exc)) from exc
    if root.tag not in ("configuration", "sumoConfiguration"):
        raise DataError(path, root.tag, "a SUMO configuration (<configuration> or <sumoConfiguration>)")
    folder = path.parent
    nets = _files(_value(root, "input", "net-file"), folder, path, "net-file")
    if len(nets) != 1:
        raise DataError(path, "input/net-file", "one net file", f"{len(nets)}")
    return SumoConfig(
        path=path,
        net_file=nets[0],
        route_files=_files(_value(root, "input", "route-files"), folder, path, "route-files"),
        additional_files=_files(_value(root, "input", "additional-files"), folder, path, "additional-files"),
        begin_s=_seconds(_value(root, "time", "begin"), path, "time/begin") or 0.0,
        end_s=_seconds(_value(root, "time", "end"), path, "time/end"),
        step_s=_seconds(_value(root, "time", "step-length"), path, "time/step-length"),
    )


BUILTIN_TYPES = frozenset({"DEFAULT_VEHTYPE", "DEFAULT_PEDTYPE", "DEFAULT_BIKETYPE", "DEFAULT_TAXITYPE",
                           "DEFAULT_RAILTYPE", "DEFAULT_CONTAINERTYPE"})
"""vType ids that SUMO defines itself."""
SUMO_CAR_FOLLOW_MODEL = "Krauss"
"""SUMO's own car-following model: what a vType without ``carFollowModel`` drove with when SUMO
recorded it, and is written into the kept vType so that an episode (whose default for vehicles
without a vType of their own is another model) drives it the same way."""


def kept_elements(files: tuple[Path, ...] | list[Path]) -> list[ET.Element]:
    """The KEPT_ELEMENTS of route and additional files, in file order (a later definition of an id
    replaces an earlier one, as SUMO would refuse the duplicate). vTypes get SUMO's default
    car-following model written in where they name none."""
    found: dict[tuple[str, str], ET.Element] = {}
    for f in files:
        try:
            root = ET.parse(f).getroot()
        except ET.ParseError as exc:
            raise DataError(f, None, "well-formed XML", str(exc)) from exc
        for el in root:
            if el.tag not in KEPT_ELEMENTS:
                continue
            for vtype in [el] if el.tag == "vType" else el.iter("vType"):
                vtype.set("carFollowModel", vtype.get("carFollowModel", SUMO_CAR_FOLLOW_MODEL))
            # A distribution that replaces one of SUMO's default types (cross.rou.xml's DEFAULT_VEHTYPE)
            # would replace it in every episode too: its members are kept as types of their own.
            members = [el] if not (el.tag == "vTypeDistribution" and el.get("id") in BUILTIN_TYPES) else list(el.iter("vType"))
            for member in members:
                if member is not el:
                    member.attrib.pop("probability", None)
                key = (member.tag, member.get("id", "") + "|" + member.get("programID", ""))
                found.pop(key, None)
                found[key] = member
    return list(found.values())


def write_additional(elements: list[ET.Element], path: str | Path) -> Path:
    """An additional file holding ``elements``."""
    root = ET.Element("additional")
    root.extend(elements)
    ET.indent(root)
    path = Path(path)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path
