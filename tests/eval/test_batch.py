"""Batches: specs and their parsing, the worker pools, backend independence, resume after a kill, and
episodes that fail while the rest go on."""

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from eval.batch import (
    BatchConfig,
    ProcessExecutor,
    RunOptions,
    episode_key,
    episode_specs,
    parse_planners,
    parse_seeds,
    run_batch,
)
from sumo_scenarios.errors import DataError

ROOT = Path(__file__).resolve().parents[2]
TIMING_COLUMNS = ["wall_time_s", "planner_time_p50_ms", "planner_time_p95_ms"]


# --------------------------------------------------------------------------- parsing (no SUMO)

def test_planner_specs_with_options_and_checkpoints(tmp_path):
    ck = tmp_path / "full.pt"
    ck.write_bytes(b"weights")
    specs = parse_planners("pdm, idm(target_speed_mps=10.5,name=\"x\"),learned:full", {"full": str(ck)})
    assert [s.label for s in specs] == ["pdm", 'idm(target_speed_mps=10.5,name="x")', "learned:full"]
    assert specs[1].options == (("name", "x"), ("target_speed_mps", 10.5))
    assert specs[2].name == "learned" and specs[2].checkpoint == str(ck.resolve())
    assert specs[2].checkpoint_sha256 == hashlib.sha256(b"weights").hexdigest()
    with pytest.raises(DataError, match="--checkpoint other=PATH"):
        parse_planners("learned:other", {"full": str(ck)})
    with pytest.raises(DataError):
        parse_planners("pdm:full", {"full": str(ck)})


def test_seeds_and_keys():
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4)
    assert parse_seeds("3,1-2,3") == (1, 2, 3)
    with pytest.raises(DataError):
        parse_seeds("4-2")
    key = episode_key("tiny-cross/v00_WE@1.0", "learned:full", "replay", 3)
    assert key == "tiny-cross+v00_WE@1.0__learned-full__replay__s3"
    assert "/" not in key and ":" not in key


# ---------------------------------------------------------------------- the process pool (no SUMO)

def nap(what):
    """A task for the pool tests: sleep that long, or exit the worker process abruptly."""
    if what == "die":
        os._exit(3)
    time.sleep(what)
    return what


def test_process_pool_kills_a_stuck_task_replaces_a_dead_worker_and_goes_on():
    items = [0.0, 60.0, 0.1, "die", 0.0]
    start = time.monotonic()
    with ProcessExecutor(workers=2) as pool:
        results = {r.index: r for r in pool.imap(nap, items, timeout_s=2.0)}
    assert time.monotonic() - start < 30  # the 60 s task was not waited for
    assert sorted(results) == list(range(len(items)))
    assert results[1].error_type == "EpisodeTimeout"
    assert results[3].error_type == "WorkerDied"
    assert [results[i].value for i in (0, 2, 4)] == [0.0, 0.1, 0.0]


# ------------------------------------------------------------------------------ batches in SUMO

def four_episodes(cache) -> BatchConfig:
    # a turning ego, two cheap planners, both traffic modes: 4 episodes
    return BatchConfig(scenarios="tiny-cross/v03_WN@3.0", planners=parse_planners("constant-velocity,idm"),
                       traffic=("replay", "reactive"), seeds=(1,), cache=str(cache))


@pytest.fixture(scope="module")
def sequential_rows(tiny_cache, tmp_path_factory):
    rows = run_batch(four_episodes(tiny_cache), tmp_path_factory.mktemp("seq"), RunOptions(progress=False))
    assert len(rows) == 4 and (rows["status"] == "ok").all(), rows[["key", "error"]]
    return rows


def _results(rows: pd.DataFrame) -> pd.DataFrame:
    return rows.drop(columns=TIMING_COLUMNS)


@pytest.mark.sumo
def test_process_backend_gives_the_sequential_results(sequential_rows, tiny_cache, tmp_path):
    rows = run_batch(four_episodes(tiny_cache), tmp_path, RunOptions(backend="process", workers=2, progress=False))
    pd.testing.assert_frame_equal(_results(rows), _results(sequential_rows))
    stored = pd.read_parquet(tmp_path / "episodes.parquet")
    pd.testing.assert_frame_equal(_results(stored), _results(sequential_rows), check_dtype=False)


@pytest.mark.sumo
def test_ray_backend_gives_the_sequential_results(sequential_rows, tiny_cache, tmp_path):
    pytest.importorskip("ray")
    rows = run_batch(four_episodes(tiny_cache), tmp_path, RunOptions(backend="ray", workers=2, progress=False))
    pd.testing.assert_frame_equal(_results(rows), _results(sequential_rows))


EVAL_ARGS = ["--scenarios", "tiny-cross/v00_WE@1.0,tiny-cross/v02_EW@2.0", "--planners", "idm",
             "--traffic", "replay,reactive", "--seeds", "0-1", "--workers", "1",
             "--car-follow-model", "Krauss"]  # 6 episodes: replay once, reactive (random drivers) per seed


@pytest.mark.sumo
def test_a_killed_run_resumes_with_every_episode_exactly_once(tiny_cache, tmp_path):
    from eval.cli import main

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "eval.cli", "--cache", str(tiny_cache), "eval", *EVAL_ARGS, "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not list((out / "episodes").glob("*.json")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = {p.name: p.stat().st_mtime_ns for p in (out / "episodes").glob("*.json")}
    assert 1 <= len(before) < 6, "the run was not killed midway"
    assert not (out / "episodes.parquet").exists()

    assert main(["--cache", str(tiny_cache), "eval", *EVAL_ARGS, "--out", str(out), "--resume"]) == 0
    rows = pd.read_parquet(out / "episodes.parquet")
    assert len(rows) == 6 and rows["key"].is_unique and (rows["status"] == "ok").all()
    specs = episode_specs(BatchConfig(scenarios=EVAL_ARGS[1], planners=parse_planners("idm"),
                                      seeds=(0, 1), cache=str(tiny_cache), car_follow_model="Krauss"))
    assert sorted(rows["key"]) == sorted(s.key for s in specs)
    after = {p.name: p.stat().st_mtime_ns for p in (out / "episodes").glob("*.json")}
    assert all(after[name] == mtime for name, mtime in before.items())  # finished episodes were not rerun
    assert main(["--cache", str(tiny_cache), "eval", *EVAL_ARGS, "--out", str(out)]) == 2  # not without --resume


@pytest.mark.sumo
def test_resume_reruns_the_episodes_of_a_checkpoint_that_changed(tiny_cache, tmp_path):
    import torch

    from planner.checkpoint import planner_payload, save_checkpoint
    from planner.dataset import DataConfig
    from planner.model import ConstraintPlanner, ModelConfig

    def write_checkpoint(seed: int) -> Path:
        torch.manual_seed(seed)
        model = ConstraintPlanner(ModelConfig(), use_constraint=True)
        return save_checkpoint(tmp_path / "m.pt", planner_payload(model, "collision", DataConfig()))

    def run() -> pd.DataFrame:
        config = BatchConfig(scenarios="tiny-cross/v00_WE@1.0", traffic=("replay",), cache=str(tiny_cache),
                             planners=parse_planners("learned:m,idm", {"m": str(tmp_path / "m.pt")}))
        return run_batch(config, tmp_path / "out", RunOptions(resume=True, progress=False)).set_index("planner")

    write_checkpoint(0)
    first = run()
    idm_file = next((tmp_path / "out" / "episodes").glob("*idm*.json"))
    idm_mtime = idm_file.stat().st_mtime_ns
    assert run()["checkpoint_sha256"].equals(first["checkpoint_sha256"])  # same file: nothing reruns
    write_checkpoint(1)
    again = run()
    assert again.loc["learned:m", "checkpoint_sha256"] != first.loc["learned:m", "checkpoint_sha256"]
    assert idm_file.stat().st_mtime_ns == idm_mtime  # the rule-based planner's episode was kept


@pytest.mark.sumo
def test_resume_reruns_the_episodes_of_other_code(tiny_cache, tmp_path, monkeypatch):
    import eval.batch

    config = BatchConfig(scenarios="tiny-cross/v00_WE@1.0", traffic=("replay",), cache=str(tiny_cache),
                         planners=parse_planners("idm"))

    def run(git: str, code: str) -> pd.DataFrame:
        monkeypatch.setattr(eval.batch, "project_versions",
                            lambda: {"conplan_version": "1.0", "git_hash": git, "code_sha256": code})
        return run_batch(config, tmp_path / "out", RunOptions(resume=True, progress=False))

    run("aaa", "c1")
    episode = next((tmp_path / "out" / "episodes").glob("*.json"))
    mtime = episode.stat().st_mtime_ns
    assert run("bbb", "c1")["git_hash"].tolist() == ["aaa"]  # a commit of docs only: kept
    assert episode.stat().st_mtime_ns == mtime
    assert run("bbb", "c2")["code_sha256"].tolist() == ["c2"]  # other sources: run again


@pytest.mark.sumo
def test_resume_refuses_another_car_following_model(tiny_cache, tmp_path):
    def config(model: str) -> BatchConfig:
        return BatchConfig(scenarios="tiny-cross/v00_WE@1.0", traffic=("reactive",), cache=str(tiny_cache),
                           planners=parse_planners("expert"), car_follow_model=model)

    run_batch(config("IDM"), tmp_path / "out", RunOptions(progress=False))
    with pytest.raises(DataError, match="batch.car_follow_model"):
        run_batch(config("Krauss"), tmp_path / "out", RunOptions(resume=True, progress=False))


def _copy_recording(src: Path, dst: Path, new_id: str) -> None:
    """The recording at ``src`` under a new recording id (and scenario ids) at ``dst``."""
    shutil.copytree(src, dst)
    doc = json.loads((dst / "recording.json").read_text())
    old = doc["meta"]["id"]
    doc["meta"]["id"] = new_id
    for sc in doc["scenarios"]:
        sc["id"] = sc["id"].replace(f"{old}/", f"{new_id}/")
        sc["recording_id"] = new_id
    (dst / "recording.json").write_text(json.dumps(doc))


@pytest.mark.sumo
def test_a_corrupt_net_and_a_timeout_become_error_rows_and_the_others_finish(tiny_recording, tmp_path):
    cache = tmp_path / "cache"
    _copy_recording(tiny_recording.root, cache / "tiny" / "tiny-cross", "tiny-cross")
    _copy_recording(tiny_recording.root, cache / "tiny" / "tiny-bad", "tiny-bad")
    net = cache / "tiny" / "tiny-bad" / tiny_recording.meta.map_file
    net.write_bytes(b"\x00garbage, not a SUMO net <net><edge")
    config = BatchConfig(scenarios="tiny-bad/v00_WE@1.0,tiny-cross/v00_WE@1.0",
                         planners=parse_planners("constant-velocity"), traffic=("replay",), cache=str(cache))
    rows = run_batch(config, tmp_path / "out", RunOptions(progress=False)).set_index("recording_id")
    assert rows.loc["tiny-bad", "status"] == "error" and rows.loc["tiny-bad", "error_type"]
    assert rows.loc["tiny-bad", "error"]
    assert rows.loc["tiny-cross", "status"] == "ok" and rows.loc["tiny-cross", "progress"] > 0.9

    slow = BatchConfig(scenarios="tiny-cross/v00_WE@1.0", planners=parse_planners("constant-velocity"),
                       traffic=("replay",), cache=str(cache), time_limit_s=1e-6)
    row = run_batch(slow, tmp_path / "slow", RunOptions(progress=False)).iloc[0]
    assert (row["status"], row["error_type"]) == ("error", "EpisodeTimeout")


@pytest.mark.sumo
def test_eval_table_render_and_report_from_the_command_line(tiny_cache, tmp_path, capsys):
    import imageio.v3 as iio

    from eval.cli import main

    out = tmp_path / "out"
    assert main(["--cache", str(tiny_cache), "eval", "--scenarios", "tiny-cross/v01_WE@1.0", "--planners", "pdm",
                 "--traffic", "replay,reactive", "--out", str(out), "--steps"]) == 0
    assert "| tiny | pdm | reactive |" in capsys.readouterr().out
    rows = pd.read_parquet(out / "episodes.parquet")
    key = rows["key"].iloc[0]
    steps = pd.read_parquet(out / "steps" / f"{key}.parquet")
    assert len(steps) == rows["steps"].iloc[0] + 10 + 1  # 1 s of history, then the planner's steps
    assert (steps["chosen"] >= 0).sum() == rows["steps"].iloc[0]  # a plan every step after the take-over
    config = json.loads((out / "config.json").read_text())
    assert set(config["episodes"]) == set(rows["key"]) and config["batch"]["keep_steps"]

    assert main(["render", "--episode", f"{out}:{key}", "--out", str(tmp_path / "ep.gif"), "--every", "30"]) == 0
    assert iio.imread(tmp_path / "ep.gif").shape[0] == 4  # steps 0, 30, 60, 90
    assert main(["render", "--episode", f"{out}:{key}", "--out", str(tmp_path / "stored.png"), "--step", "40"]) == 0
    for f in (out / "steps").glob(f"{key}.*"):
        f.unlink()
    assert main(["render", "--episode", f"{out}:{key}", "--out", str(tmp_path / "rerun.png"), "--step", "40"]) == 0
    assert "re-ran it from its spec" in capsys.readouterr().out
    assert (iio.imread(tmp_path / "rerun.png") == iio.imread(tmp_path / "stored.png")).all()  # deterministic

    assert main(["report", str(out), "--snapshots", "2"]) == 0
    html = (out / "report" / "report.html").read_text()
    assert html.count("data:image/png;base64") >= 5  # bars, two scatters, two snapshots
    assert (out / "table.md").is_file()


@pytest.mark.sumo
def test_a_replay_batch_over_three_seeds_runs_each_episode_once(tiny_cache, tmp_path):
    config = BatchConfig(scenarios="tiny-cross/v00_WE@1.0", planners=parse_planners("idm"), traffic=("replay",),
                         seeds=(0, 1, 2), cache=str(tiny_cache))
    rows = run_batch(config, tmp_path, RunOptions(progress=False))
    assert len(rows) == 1 and rows["seed"].tolist() == [0] and rows["seed_independent"].tolist() == [True]


@pytest.mark.sumo
def test_the_seed_is_run_where_something_is_random(tiny_cache):
    def episodes(planners: str, traffic: str, model: str = "IDM") -> list[int]:
        config = BatchConfig(scenarios="tiny-cross/v00_WE@1.0", planners=parse_planners(planners),
                             traffic=(traffic,), seeds=(0, 1, 2), cache=str(tiny_cache), car_follow_model=model)
        return [s.seed for s in episode_specs(config)]

    assert episodes("pdm", "reactive") == [0]  # SUMO's IDM drivers draw no random numbers
    assert episodes("pdm", "reactive", "Krauss") == [0, 1, 2]  # Krauss's drivers dawdle at random
    assert episodes("pdm", "replay", "Krauss") == [0]
    user = "tests.eval.test_planner_lookup:Straight"  # a planner of one's own may draw random numbers
    assert episodes(user, "replay") == [0, 1, 2]
    assert episodes("tests.eval.test_planner_lookup:DeterministicStraight", "replay") == [0]
