import json

import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.convert.quality import centreline_agreement, map_quality, write_quality
from sumo_scenarios.log import validate_log
from sumo_scenarios.roadmap import load_roadmap


def row(frame, agent, kind, x, y, heading=0.0, length=4.0, width=1.8):
    return {"frame": frame, "t": frame * 0.1, "agent_id": agent, "kind": kind, "x": x, "y": y,
            "heading": heading, "speed": 10.0, "length": length, "width": width}


@pytest.mark.sumo
def test_counts_inside_matched_and_overlapping(road_net, tmp_path):
    rows = [row(f, "on", "car", 10.0 + f, -1.6) for f in range(30)]
    rows += [row(f, "off", "car", 10.0 + f, 30.0) for f in range(30)]  # a parallel street the map lacks
    rows += [row(f, "close", "car", 12.0 + f, -1.6) for f in range(30)]  # 2 m behind "on": overlapping
    rows += [row(f, "walker", "pedestrian", 50.0, 30.0, length=0.5, width=0.5) for f in range(30)]
    log = validate_log(pd.DataFrame(rows))
    q = map_quality(load_roadmap(road_net), log)
    assert (q.vehicle_positions, q.positions_inside) == (90, 60)  # pedestrians do not count
    assert q.inside_share == pytest.approx(2 / 3)
    assert (q.vehicle_tracks, q.tracks_matched) == (3, 2)
    assert (q.overlapping_pairs, q.vehicle_overlapping_pairs) == (1, 1)
    stored = json.loads(write_quality(q, tmp_path).read_text())
    assert stored["positions_inside"] == 60 and stored["matched_share"] == pytest.approx(2 / 3)
    assert "66.7%" in q.format()


@pytest.mark.sumo
def test_centreline_agreement_needs_the_right_place_and_direction(road_net):
    rm = load_roadmap(road_net)
    x = np.linspace(0.0, 100.0, 11)
    east = np.stack([x, np.full_like(x, -1.6)], axis=1)
    assert centreline_agreement(rm, [east]) == 1.0
    assert centreline_agreement(rm, [east + [0.0, -1.0]]) == 0.0  # 1 m beside the lane
    # Driving east on the westbound lane: the place is right but the direction is not.
    assert centreline_agreement(rm, [east + [0.0, 3.2]]) == 0.0
    assert centreline_agreement(rm, [east[::-1] + [0.0, 3.2]]) == 1.0
