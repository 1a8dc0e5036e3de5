"""Signal logs: their checks, look-ups of a light's state and next switch, the signal links of a net,
and the switches SUMO records while authoring."""

import pandas as pd
import pytest

from sumo_scenarios.errors import DataError
from sumo_scenarios.signals import SignalTimeline, validate_signals

LOG = pd.DataFrame({"t": [0.0, 20.0, 40.0], "tls_id": ["C"] * 3, "state": ["rG", "Gr", "yr"]})


def test_a_light_holds_each_state_until_its_next_switch():
    timeline = SignalTimeline(LOG)
    assert [timeline.state("C", t) for t in (-5.0, 0.0, 19.9, 20.0, 45.0)] == ["rG", "rG", "rG", "Gr", "yr"]
    assert timeline.time_to_switch_s("C", 12.5) == pytest.approx(7.5)
    assert timeline.time_to_switch_s("C", 41.0) == float("inf")
    assert timeline.state("other", 1.0) is None and timeline.lights == ("C",)


@pytest.mark.parametrize(("change", "field"), [
    ({"state": ["rG", "Gx", "yr"]}, "state"),
    ({"state": ["rG", "G", "yr"]}, "state"),
    ({"t": [0.0, float("nan"), 40.0]}, "t"),
    ({"t": [0.0, 0.0, 40.0]}, "t"),
])
def test_a_bad_signal_log_is_refused_naming_the_column(change, field):
    with pytest.raises(DataError, match=f"field '{field}'"):
        validate_signals(LOG.assign(**change), "signals.parquet")


@pytest.mark.sumo
def test_the_net_knows_its_signal_links_and_authoring_records_the_switches(signal_net):
    from sumo_scenarios.record import record_traffic
    from sumo_scenarios.roadmap import load_roadmap

    links = load_roadmap(signal_net).signal_links
    assert [(x.tls_id, x.link_index, x.from_lane, x.to_lane) for x in links] == [("C", 0, "W2C_0", "C2E_0")]
    routes = signal_net.parent / "one.rou.xml"
    routes.write_text('<routes><vehicle id="a" depart="0"><route edges="W2C C2E"/></vehicle></routes>')
    traffic = record_traffic(signal_net, [routes], duration_s=50.0, seed=0)
    assert traffic.signals[["t", "tls_id", "state"]].values.tolist() == [
        [0.0, "C", "r"], [20.0, "C", "G"], [40.0, "C", "y"], [43.0, "C", "r"]]
    front = traffic.log[traffic.log["agent_id"] == "a"]
    assert front[front["t"] < 20.0]["x"].max() < 0.0  # SUMO's driver waited at the red light
