"""Closed-loop validation of a training run: its checkpoints drive a fixed set of validation
scenarios, and the run keeps the one that drives best (planner.train's ``closed_loop`` hook).

Open-loop validation scores (ADE, the chosen candidate's violations on logged scenes) did not say
which checkpoints drive: issue 10's shipped checkpoints had good open-loop figures and left the road
in most episodes. The score here is what an episode is for: ``success - 0.5 (collision + off-road +
stuck)``, each a rate over the episodes (at-fault collisions), so that a checkpoint that fails
without harm beats one that crashes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

PENALTY = 0.5
"""What each failure kind costs in the score, beside the success it already prevents."""
DEFAULT_SCENARIOS = "ind:val:30,trafficjams:val:30"
"""60 episodes: on 24 the score moved by a tenth between neighbouring epochs, and it favoured a
checkpoint that stood back (issue 10)."""


@dataclass(frozen=True)
class ClosedLoopValidation:
    """Runs ``scenarios`` (a catalog selection) under ``traffic`` with a checkpoint, ``workers``
    episodes side by side (process backend with more than one)."""

    scenarios: str = DEFAULT_SCENARIOS
    traffic: str = "replay"
    workers: int = 2
    cache: str | None = None

    def __call__(self, checkpoint: Path) -> dict[str, float]:
        import torch

        from eval.batch import (
            BatchConfig,
            default_backend,
            episode_specs,
            make_executor,
            parse_planner,
            run_spec,
        )

        planner = parse_planner(f"learned(checkpoint={Path(checkpoint).resolve()})")
        specs = episode_specs(BatchConfig(self.scenarios, (planner,), (self.traffic,), (0,), cache=self.cache))
        rows = []
        threads = torch.get_num_threads()  # the learned planner plans on one; training goes on with its own
        try:
            with make_executor(default_backend(self.workers), self.workers) as pool:
                for task in pool.imap(run_spec, specs):
                    rows.append(task.value.row if task.ok else {"status": "error", "error": task.error})
        finally:
            torch.set_num_threads(threads)
        failed = [r for r in rows if r.get("status") != "ok"]
        if rows and len(failed) == len(rows):
            raise RuntimeError(f"closed-loop validation of {checkpoint}: every episode failed, the first with "
                               f"{failed[0].get('error_type', '')}: {failed[0].get('error', '')}")
        return closed_loop_figures(rows)


def closed_loop_figures(rows: list[dict]) -> dict[str, float]:
    """Success, at-fault collision, off-road and stuck rates over episode rows (an error row counts as
    a failure of every kind), progress, and the score."""
    def rate(key: str, failed: bool) -> float:
        return float(np.mean([bool(r[key]) if r.get("status") == "ok" else failed for r in rows])) if rows else 0.0

    figures = {
        "success": rate("success", False),
        "collision": rate("at_fault_collision", True),
        "offroad": rate("offroad", True),
        "stuck": rate("stuck", True),
        "progress": float(np.mean([r["progress"] if r.get("status") == "ok" else 0.0 for r in rows])) if rows else 0.0,
        "episodes": float(len(rows)),
        "errors": float(sum(r.get("status") != "ok" for r in rows)),
    }
    figures["score"] = figures["success"] - PENALTY * (figures["collision"] + figures["offroad"] + figures["stuck"])
    return figures
