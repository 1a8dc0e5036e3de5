"""Building SUMO nets with netconvert: one runner that always keeps dataset coordinates, and plain XML
(nodes, edges, connections) written from simple Python descriptions.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from sumo_scenarios.errors import DataError

NETCONVERT_TIMEOUT_S = 300.0
"""A plain-XML intersection converts in well under a second; a city-sized OSM import in minutes."""
MAX_REPORTED_ERROR_LINES = 20

Description = Mapping[str, object]
"""One XML element as a mapping of attribute names to values (str, int, float, bool, or a point list)."""


def sumo_binary(name: str) -> str:
    """The path of one of SUMO's programs (netconvert, sumo, duarouter ...) of this environment."""
    import sumolib  # heavy, and only needed where a program runs

    return sumolib.checkBinary(name)


def _input_files(args: Sequence[str | Path]) -> list[str]:
    """The existing files that a command line names (option values may list several, comma-separated)."""
    found = []
    for arg in map(str, args):
        if arg.startswith("-"):
            continue
        found += [part for part in arg.split(",") if part and os.path.isfile(part)]
    return found


def _error_lines(output: str) -> list[str]:
    lines = [ln.strip() for ln in output.splitlines() if ln.strip().startswith("Error")]
    if not lines:  # a crash without SUMO's "Error:" prefix: show the end of what it printed
        lines = [ln.strip() for ln in output.splitlines() if ln.strip()][-MAX_REPORTED_ERROR_LINES:]
    return lines[:MAX_REPORTED_ERROR_LINES]


def run_sumo_program(name: str, args: Sequence[str | Path], *, timeout_s: float, inputs: Sequence[str] | None = None) -> str:
    """Run one SUMO program with ``args``, returning what it printed; a failure raises a DataError
    that names the input files (by default the existing files that ``args`` name) and quotes the
    program's error lines.
    """
    cmd = [sumo_binary(name), *map(str, args)]
    named = ", ".join(_input_files(cmd[1:]) if inputs is None else inputs) or "(no input file)"
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired as exc:
        raise DataError(named, None, f"{name} to finish within {timeout_s:.0f} s", "a timeout") from exc
    output = proc.stdout + proc.stderr
    if proc.returncode != 0:
        raise DataError(named, None, f"input that {name} accepts",
                        f"exit status {proc.returncode}: " + " | ".join(_error_lines(output)))
    return output


def run_netconvert(args: Sequence[str | Path], out_net: str | Path, *, timeout_s: float = NETCONVERT_TIMEOUT_S) -> Path:
    """Run netconvert with ``args`` writing ``out_net``, and return its path.

    Always adds ``--offset.disable-normalization`` so that net coordinates equal the input's (the
    dataset frame). The net is written to a temporary sibling and renamed, so that a failure leaves
    no partial file; the DataError names the input files and netconvert's error lines.
    """
    out_net = Path(out_net)
    out_net.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{out_net.name}.", suffix=".partial", dir=out_net.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        run_sumo_program("netconvert", [*map(str, args), "--offset.disable-normalization", "--output-file", str(tmp)],
                         timeout_s=timeout_s, inputs=_input_files(args))
        tmp.replace(out_net)
    finally:
        tmp.unlink(missing_ok=True)
    return out_net


def _xml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (str, int, float)):
        return str(value)
    # A point list such as an edge's shape: [(x, y), ...] -> "x,y x,y".
    return " ".join(",".join(str(float(c)) for c in point) for point in value)  # type: ignore[union-attr]


def _element(tag: str, desc: Description, children_key: str | None = None, child_tag: str = "") -> ET.Element:
    attrs = {k: _xml_value(v) for k, v in desc.items() if k != children_key}
    el = ET.Element(tag, attrs)
    if children_key:
        for child in desc.get(children_key, ()):  # type: ignore[union-attr]
            ET.SubElement(el, child_tag, {k: _xml_value(v) for k, v in child.items()})
    return el


def _write_xml(root: ET.Element, path: Path) -> Path:
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
    return path


def _check_descriptions(nodes: Sequence[Description], edges: Sequence[Description], where: Path) -> None:
    node_ids = set()
    for i, node in enumerate(nodes):
        for key in ("id", "x", "y"):
            if key not in node:
                raise DataError(where, f"nodes[{i}].{key}", "a node attribute", f"keys {sorted(node)}")
        node_ids.add(str(node["id"]))
    for i, edge in enumerate(edges):
        for key in ("id", "from", "to"):
            if key not in edge:
                raise DataError(where, f"edges[{i}].{key}", "an edge attribute", f"keys {sorted(edge)}")
        for key in ("from", "to"):
            if str(edge[key]) not in node_ids:
                raise DataError(where, f"edges[{i}].{key}", "the id of a described node", repr(edge[key]))


def build_plain_net(
    nodes: Sequence[Description],
    edges: Sequence[Description],
    out_net: str | Path,
    connections: Sequence[Description] | None = None,
    extra_args: Iterable[str] = (),
) -> Path:
    """Write plain XML from descriptions and convert it into ``out_net``.

    ``nodes``: ``{"id", "x", "y", ["type", ...]}``; ``edges``: ``{"id", "from", "to", ["numLanes",
    "speed", "priority", "shape": [(x, y), ...], "lanes": [{"index", "allow", ...}], ...]}``;
    ``connections``: ``{"from", "to", ["fromLane", "toLane", ...]}``. Any other key is written as an
    attribute of the same name (netconvert's plain-XML vocabulary).
    """
    out_net = Path(out_net)
    _check_descriptions(nodes, edges, out_net)
    with tempfile.TemporaryDirectory(prefix="conplan-plain-") as tmp:
        tmp_dir = Path(tmp)
        nod = ET.Element("nodes")
        nod.extend(_element("node", n) for n in nodes)
        edg = ET.Element("edges")
        edg.extend(_element("edge", e, children_key="lanes", child_tag="lane") for e in edges)
        args = ["--node-files", str(_write_xml(nod, tmp_dir / "net.nod.xml")),
                "--edge-files", str(_write_xml(edg, tmp_dir / "net.edg.xml"))]
        if connections:
            con = ET.Element("connections")
            con.extend(_element("connection", c) for c in connections)
            args += ["--connection-files", str(_write_xml(con, tmp_dir / "net.con.xml"))]
        return run_netconvert([*args, *extra_args], out_net)
