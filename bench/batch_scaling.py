"""How a batch scales with worker processes: the same 20 episodes with 1 and with 2 workers.

The episodes are the idm planner on 10 tiny scenarios under replay and reactive traffic (seed 0),
run through the process backend (eval.batch.ProcessExecutor). Each pool is started and warmed up (one
episode per worker: imports, libsumo, the road map) before the clock starts, so the figure is the
steady-state throughput that a long batch sees. Prints the wall times, the speed-up and the simulated
seconds per wall-clock second per worker, and exits non-zero when the speed-up misses the target.

    python bench/batch_scaling.py [--selection tiny:test:10] [--planner idm] [--repeats 1]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

TARGET_SPEEDUP = 1.8
WORKER_COUNTS = (1, 2)


def timed_batch(specs, workers: int) -> tuple[float, float, float]:
    """Wall seconds, simulated seconds and the mean episode wall time of running ``specs`` on a warm pool
    of ``workers`` processes."""
    from eval.batch import ProcessExecutor, run_spec

    with ProcessExecutor(workers) as pool:
        pool.wait_ready()
        list(pool.imap(run_spec, specs[:workers]))  # one warm-up episode per worker
        start = time.perf_counter()
        results = list(pool.imap(run_spec, specs))
        wall = time.perf_counter() - start
    rows = [r.value.row for r in results if r.ok]
    failed = [r for r in rows if r["status"] != "ok"] + [r for r in results if not r.ok]
    if failed:
        raise SystemExit(f"{len(failed)} episodes failed, e.g. {failed[0]}")
    return wall, sum(r["sim_time_s"] for r in rows), statistics.mean(r["wall_time_s"] for r in rows)


def main(argv=None) -> int:
    from eval.batch import BatchConfig, episode_specs, parse_planners
    from sumo_scenarios.families import build_families

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--selection", default="tiny:test:10", help="scenarios (x 2 traffic modes)")
    parser.add_argument("--planner", default="idm")
    parser.add_argument("--repeats", type=int, default=1, help="runs per worker count (the median counts)")
    parser.add_argument("--cache", default=None, help="scenario cache (default: $CONPLAN_CACHE or ~/.cache/conplan)")
    args = parser.parse_args(argv)
    build_families([args.selection.split(":")[0]], cache=args.cache)
    specs = episode_specs(BatchConfig(scenarios=args.selection, planners=parse_planners(args.planner),
                                      cache=args.cache))
    print(f"{len(specs)} episodes ({args.planner}, {args.selection}, replay + reactive), "
          f"{os.cpu_count()} CPUs, load average before {os.getloadavg()[0]:.2f}")
    walls: dict[int, list[float]] = {w: [] for w in WORKER_COUNTS}
    episode_s: dict[int, list[float]] = {w: [] for w in WORKER_COUNTS}
    sim_s = 0.0
    for _ in range(args.repeats):  # interleaved, so that machine noise hits both alike
        for workers in WORKER_COUNTS:
            wall, sim_s, mean_episode_s = timed_batch(specs, workers)
            walls[workers].append(wall)
            episode_s[workers].append(mean_episode_s)
    med = {w: statistics.median(v) for w, v in walls.items()}
    for w in WORKER_COUNTS:
        # an episode that takes longer with more workers means the workers compete for the CPUs
        print(f"  {w} worker{'s' if w > 1 else ' '}: {med[w]:6.2f} s wall, "
              f"{sim_s / med[w] / w:6.1f} simulated s per wall s per worker, "
              f"{statistics.median(episode_s[w]):.3f} s per episode")
    speedup = med[1] / med[2]
    print(f"  speed-up 1 -> 2 workers: {speedup:.2f} (target >= {TARGET_SPEEDUP}); "
          f"load average after {os.getloadavg()[0]:.2f}")
    return 0 if speedup >= TARGET_SPEEDUP else 1


if __name__ == "__main__":
    sys.exit(main())
