"""Closed-loop speed: simulated seconds per wall second of each planner, on one core, in one run.

One process, one thread (torch, OpenMP and MKL set to 1): the way a batch worker runs. A fixed set of
test scenarios of both bundled families (``ind`` and ``trafficjams``), each planner under replay and
reactive traffic, scenario-major so that machine noise hits every planner alike. Prints per planner and
traffic mode the simulated seconds per wall second, its ratio to ``expert`` in the same run, and where
an episode's wall time goes per step (SUMO's step, the ghost moves, the read-back, scene building, the
plan, the metrics at the end, the rest of the loop). Exits non-zero when a target of issue 11 is
missed: ``learned`` at least 50x real time and 0.5x ``expert``; ``idm`` and ``pdm`` 0.6x ``expert``.

    python bench/closed_loop_speed.py [--per-family 5] [--traffic replay,reactive]
        [--checkpoint planner/checkpoints/collision+offroad+stuck.pt]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy and torch load: one core, as a batch worker

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402
from pathlib import Path  # noqa: E402

PLANNERS = ("expert", "constant-velocity", "idm", "pdm", "learned")
CHECKPOINT = Path(__file__).resolve().parent.parent / "planner" / "checkpoints" / "collision+offroad+stuck.pt"
LEARNED_MIN_REALTIME = 50.0
LEARNED_MIN_OF_EXPERT = 0.5
RULES_MIN_OF_EXPERT = 0.6
PARTS = ("sumo step", "moves", "read-back", "scene", "plan", "metrics")


class Profiler:
    """Wall seconds per part, accumulated into ``current`` (switched per episode) by wrapping, once, the
    functions the episode loop calls: SUMO's step, the actors' moves and read-back, scene building and
    the end-of-episode metrics; plans are timed by ``TimedPlanner``."""

    def __init__(self):
        self.current: dict[str, float] = defaultdict(float)
        import libsumo

        import bridge.episode as episode
        from bridge.actors import Actors

        libsumo.simulationStep = self.timed("sumo step", libsumo.simulationStep)
        Actors.move = self.timed("moves", Actors.move)
        Actors.read = self.timed("read-back", Actors.read)
        episode.build_scene = self.timed("scene", episode.build_scene)
        for name in ("episode_metrics", "handover_figures", "_ego_on_lane"):
            setattr(episode, name, self.timed("metrics", getattr(episode, name)))

    def timed(self, part: str, fn):
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.current[part] += time.perf_counter() - t0
        return wrapper


class TimedPlanner:
    """A planner whose plan() adds to the profiler's 'plan' part."""

    def __init__(self, planner, profiler: Profiler):
        self.planner, self.name = planner, planner.name
        self.plan = profiler.timed("plan", planner.plan)

    def reset(self, scenario, recording) -> None:
        self.planner.reset(scenario, recording)


def main(argv=None) -> int:
    import torch

    from bridge.episode import EpisodeConfig, run_episode
    from planner.registry import make_planner
    from sumo_scenarios.catalog import select_scenarios

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-family", type=int, default=5, help="test scenarios of each family")
    parser.add_argument("--traffic", default="replay,reactive")
    parser.add_argument("--checkpoint", type=Path, default=CHECKPOINT)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    pairs = select_scenarios(f"ind:test:{args.per_family},trafficjams:test:{args.per_family}")
    for recording, _ in pairs:  # loaded once, outside the timings
        _ = recording.log, recording.roadmap, recording.tracks(0.1)
    planners = {name: make_planner(name, **({"checkpoint": args.checkpoint} if name == "learned" else {}))
                for name in PLANNERS}
    traffics = [t.strip() for t in args.traffic.split(",") if t.strip()]
    profiler = Profiler()
    profiles = {(p, t): defaultdict(float) for p in PLANNERS for t in traffics}
    sim = defaultdict(float)
    wall = defaultdict(float)
    steps = defaultdict(int)
    for recording, scenario in pairs:
        for traffic in traffics:
            # Untimed first run: per-recording caches (vehicle routes, map features) are filled for all.
            run_episode(recording, scenario, planners["expert"], EpisodeConfig(traffic=traffic))
            for name, planner in planners.items():
                profiler.current = profiles[(name, traffic)]
                result = run_episode(recording, scenario, TimedPlanner(planner, profiler), EpisodeConfig(traffic=traffic))
                sim[(name, traffic)] += result.sim_time_s
                wall[(name, traffic)] += result.wall_time_s
                steps[(name, traffic)] += result.steps
    print(f"{len(pairs)} scenarios ({args.per_family} ind + {args.per_family} trafficjams, test split), "
          f"1 thread, replanning at 10 Hz; checkpoint {args.checkpoint.name}")
    return _report(traffics, sim, wall, steps, profiles)


def _report(traffics, sim, wall, steps, profiles) -> int:
    ok = True
    for traffic in traffics:
        expert = sim[("expert", traffic)] / wall[("expert", traffic)]
        print(f"\n{traffic}: simulated s per wall s, ratio to expert, and ms per step by part")
        print(f"  {'planner':18s} {'sim/wall':>9s} {'/expert':>8s}  " + " ".join(f"{p:>9s}" for p in (*PARTS, "rest")))
        for name in PLANNERS:
            key = (name, traffic)
            speed = sim[key] / wall[key]
            ratio = speed / expert
            per_step = {p: profiles[key][p] * 1e3 / steps[key] for p in PARTS}
            per_step["rest"] = wall[key] * 1e3 / steps[key] - sum(per_step.values())
            missed = _missed(name, speed, ratio)
            ok &= not missed
            print(f"  {name:18s} {speed:8.1f}x {ratio:8.2f}  " + " ".join(f"{v:9.3f}" for v in per_step.values())
                  + (f"  MISSED: {missed}" if missed else ""))
    print(f"\ntargets: learned >= {LEARNED_MIN_REALTIME:g}x real time and >= {LEARNED_MIN_OF_EXPERT} x expert; "
          f"idm, pdm >= {RULES_MIN_OF_EXPERT} x expert: {'ok' if ok else 'MISSED'}")
    return 0 if ok else 1


def _missed(name: str, speed: float, ratio: float) -> str:
    if name == "learned" and (speed < LEARNED_MIN_REALTIME or ratio < LEARNED_MIN_OF_EXPERT):
        return f"needs >= {LEARNED_MIN_REALTIME:g}x and >= {LEARNED_MIN_OF_EXPERT} x expert"
    if name in ("idm", "pdm") and ratio < RULES_MIN_OF_EXPERT:
        return f"needs >= {RULES_MIN_OF_EXPERT} x expert"
    return ""


if __name__ == "__main__":
    sys.exit(main())
