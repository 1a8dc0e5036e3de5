"""What the bridge costs on top of SUMO: one recording replayed three ways in one run.

(a) bare libsumo moving every logged agent each step, no metrics;
(b) the full bridge (run_episode) with the expert ego and all metrics;
(c) the same as (a) over TraCI's socket.

Prints the wall times and the ratios, and exits non-zero when (b)/(a) exceeds issue 11's target:
1.15 on the I-80 replay, 1.5 on a tiny scenario (a sparse scene, where the bridge's fixed cost per
step weighs most).

    python bench/bridge_overhead.py [--scenario ID] [--repeats 3]

By default the recording is the real NGSIM I-80 traffic shipped with conplan (200 vehicles over 10 s),
replayed whole: the per-agent work of a busy scene, where a bridge's overhead would show; then
``TINY_SCENARIO`` when the tiny family is built. ``--scenario`` measures one scenario (target 1.5 for
a tiny one, 1.15 otherwise).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGET_DENSE_RATIO = 1.15
TARGET_TINY_RATIO = 1.5
TINY_SCENARIO = "tiny-cross/v03_WN@3.0"


def bare_replay(backend: str, recording, scenario, dt_s: float = 0.1) -> float:
    """Seconds to replay the scenario's window moving every logged agent each step, nothing else."""
    import importlib

    from bridge.session import SumoOptions, sumo_command
    from sumo_scenarios.netbuild import sumo_binary
    from sumo_scenarios.sumo_frame import centre_to_front, heading_to_sumo_angle
    from sumo_scenarios.tracks import tracks_from_log

    t0 = scenario.start_s - scenario.history_s
    tracks = tracks_from_log(recording.log, t0, scenario.end_s, dt_s)
    edge = next(lane.edge_id for lane in recording.roadmap.drivable_lanes() if not lane.internal)
    api = importlib.import_module(backend)
    start = time.perf_counter()
    api.start(sumo_command(recording.net_path, SumoOptions(step_s=dt_s, begin_s=t0), sumo_binary("sumo")))
    try:
        api.route.add("r", [edge])
        present: set[int] = set()
        fx, fy = centre_to_front(tracks.states[..., 0], tracks.states[..., 1], tracks.states[..., 2],
                                 tracks.sizes[:, 0:1])
        angle = heading_to_sumo_angle(tracks.states[..., 2])
        for k in range(tracks.steps):
            for a in np.flatnonzero(tracks.valid[:, k]):
                agent_id = tracks.ids[a]
                if a not in present:
                    api.vehicle.add(agent_id, "r", depart="now")
                    api.vehicle.setLength(agent_id, float(tracks.sizes[a, 0]))
                    api.vehicle.setWidth(agent_id, float(tracks.sizes[a, 1]))
                    api.vehicle.setSpeedMode(agent_id, 32)
                    api.vehicle.setLaneChangeMode(agent_id, 0)
                    present.add(a)
                api.vehicle.moveToXY(agent_id, "", 0, float(fx[a, k]), float(fy[a, k]), float(angle[a, k]), 2)
                api.vehicle.setSpeed(agent_id, float(tracks.states[a, k, 3]))
            for a in [a for a in present if not tracks.valid[a, k]]:
                api.vehicle.remove(tracks.ids[a])
                present.discard(a)
            api.simulationStep()
    finally:
        api.close()
    return time.perf_counter() - start


def full_bridge(recording, scenario) -> float:
    from bridge.episode import EpisodeConfig, run_episode
    from planner.registry import make_planner

    start = time.perf_counter()
    run_episode(recording, scenario, make_planner("expert"), EpisodeConfig(traffic="replay"))
    return time.perf_counter() - start


def i80_replay(tmp: Path):
    """The real NGSIM I-80 recording shipped with conplan (200 vehicles), replayed whole."""
    import sumo_scenarios
    from sumo_scenarios.convert.smarts import convert_smarts
    from sumo_scenarios.extract import replay_scenario

    data = Path(sumo_scenarios.__file__).parent / "data" / "ngsim_i80"
    recording = convert_smarts(next(data.glob("*.shf")), data / "i80.net.xml", tmp / "i80", split="test").recording
    return recording, replay_scenario(recording.meta.id, recording.log, recording.roadmap)


def main(argv=None) -> int:
    from sumo_scenarios.catalog import resolve_scenario
    from sumo_scenarios.errors import DataError

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=None, help="a scenario id (default: the NGSIM I-80 recording, replayed whole)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    if args.scenario:
        recording, scenario = resolve_scenario(args.scenario)
        target = TARGET_TINY_RATIO if recording.meta.family == "tiny" else TARGET_DENSE_RATIO
        return 0 if _measure(recording, scenario, args.repeats, target) else 1
    with tempfile.TemporaryDirectory(prefix="conplan-bench-") as tmp:
        ok = _measure(*i80_replay(Path(tmp)), args.repeats, TARGET_DENSE_RATIO)
    try:
        tiny = resolve_scenario(TINY_SCENARIO)
    except DataError:
        print(f"{TINY_SCENARIO}: not built (conplan scenarios build), skipped")
    else:
        ok &= _measure(*tiny, args.repeats, TARGET_TINY_RATIO)
    return 0 if ok else 1


def _measure(recording, scenario, repeats: int, target: float) -> bool:
    _ = recording.log, recording.roadmap  # loaded once, outside the timings
    times = {"a": [], "b": [], "c": []}
    for _ in range(repeats):  # interleaved, so that machine noise hits all three alike
        times["a"].append(bare_replay("libsumo", recording, scenario))
        times["b"].append(full_bridge(recording, scenario))
        times["c"].append(bare_replay("traci", recording, scenario))
    med = {k: statistics.median(v) for k, v in times.items()}
    steps = int(round((scenario.end_s - scenario.start_s + scenario.history_s) / 0.1)) + 1
    agents = recording.log["agent_id"].nunique()
    print(f"scenario {scenario.id}: {agents} agents, {steps} steps, median of {repeats} runs")
    print(f"  (a) bare libsumo replay      {med['a'] * 1e3:8.1f} ms")
    print(f"  (b) full bridge + metrics    {med['b'] * 1e3:8.1f} ms")
    print(f"  (c) bare replay over TraCI   {med['c'] * 1e3:8.1f} ms")
    ratio = med["b"] / med["a"]
    print(f"  (b)/(a) = {ratio:.2f}  (target <= {target}): {'ok' if ratio <= target else 'MISSED'}")
    print(f"  (c)/(a) = {med['c'] / med['a']:.2f}  (what libsumo saves over the socket)")
    return ratio <= target


if __name__ == "__main__":
    sys.exit(main())
