"""Parsing XML that users bring (maps) safely: defusedxml with DTDs forbidden, so that entity bombs
("billion laughs") and external entities are rejected before any other parser (lanelet2's, SUMO's)
sees the file.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from sumo_scenarios.errors import DataError, require_file


def parse_user_xml(path: str | Path, what: str, root_tag: str) -> ET.Element:
    """The root element of a user's XML file, checked to be ``<root_tag>``; a DataError otherwise."""
    import defusedxml
    import defusedxml.ElementTree as safe_et

    path = require_file(path, what)
    try:
        root = safe_et.parse(str(path), forbid_dtd=True).getroot()
    except defusedxml.DefusedXmlException as exc:
        raise DataError(path, None, f"a {what} without DTD or entity declarations", type(exc).__name__) from exc
    except ET.ParseError as exc:
        raise DataError(path, None, f"a {what} in well-formed XML", str(exc)) from exc
    if root.tag != root_tag:
        raise DataError(path, None, f"a {what} with a <{root_tag}> root element", f"<{root.tag}>")
    return root
