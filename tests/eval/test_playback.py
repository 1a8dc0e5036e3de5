"""`conplan run --fcd` writes what SUMO's fcdReplay.py needs to play the episode back frame by frame,
and the command it prints does so (run headless here: sumo instead of sumo-gui)."""

import re
import shlex
import subprocess
import xml.etree.ElementTree as ET

import pytest

from eval.cli import main

pytestmark = pytest.mark.sumo


def _times(path, tag: str) -> list[float]:
    return [float(el.get("time")) for _, el in ET.iterparse(path) if el.tag == tag]


def test_the_printed_replay_command_shows_every_frame_and_the_ego_is_marked(tiny_cache, tmp_path, capsys):
    fcd = tmp_path / "ep.fcd.xml"
    assert main(["--cache", str(tiny_cache), "run", "--scenario", "tiny-cross/v00_WE@1.0", "--planner", "idm",
                 "--fcd", str(fcd)]) == 0
    out = capsys.readouterr().out
    config = tmp_path / "ep.sumocfg"
    command = re.search(r"Watch it in sumo-gui:\n  (.+)", out).group(1)
    assert str(config) in command and str(fcd) in command and "fcdReplay.py" in command
    frames = _times(fcd, "timestep")
    assert len(frames) > 80
    types = {el.get("type") for _, el in ET.iterparse(fcd) if el.tag == "vehicle" and el.get("id") == "v00_WE"}
    assert types and all(t.startswith("conplan_ego") for t in types)
    others = {el.get("type") for _, el in ET.iterparse(fcd) if el.tag == "vehicle" and el.get("id") != "v00_WE"}
    assert not any(t.startswith("conplan_ego") for t in others)

    # Headless, with SUMO's summary output (one <step> per simulated step) added to the written config.
    summary = tmp_path / "summary.xml"
    root = ET.parse(config).getroot()
    ET.SubElement(ET.SubElement(root, "output"), "summary-output", {"value": str(summary)})
    ET.ElementTree(root).write(config)
    from bridge.session import sumo_binary

    headless = f"GUISIM_BINARY={shlex.quote(sumo_binary('sumo'))} {command}"
    done = subprocess.run(headless, shell=True, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    steps = _times(summary, "step")
    assert [round(t, 3) for t in steps] == [round(t, 3) for t in frames]  # every frame, at 0.1 s
