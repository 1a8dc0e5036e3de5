"""Every mistake a user can make on the command line, as a table: the command, the input it gets, the
exit status and the words of the one ``conplan: error:`` line it must print, and what must still be
there afterwards (nothing a user wrote is lost). Then signals and closed pipes, which need a process.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pytest

from eval.cli import main
from planner.vectorize import NUM_FEATURES
from tests.eval.handmade import error_row, row, write_results
from tests.sumo_scenarios.convert.files import (
    standard_ind_tracks,
    write_highd,
    write_ind,
    write_ngsim,
    write_shf,
)

ROOT = Path(__file__).resolve().parents[2]
MINE = "a file of the user's"


# ----------------------------------------------------------------------------------- inputs

def _edit_csv(path: str | Path, column: str, value: str, row_: int = 0) -> None:
    df = pd.read_csv(path, dtype=str)
    df.loc[row_, column] = value
    df.to_csv(path, index=False)


def _cut(path: str | Path, nbytes: int) -> None:
    """The file cut short inside its last line, as an interrupted download leaves it."""
    data = Path(path).read_bytes()
    Path(path).write_bytes(data[:-nbytes])


def highd(tmp: Path, file: str = "", column: str = "", value: str = "") -> str:
    """A small highD recording, with ``column`` of the first row of ``file`` set to ``value``."""
    prefix = write_highd(tmp / "data", seconds=2.0)
    if file:
        _edit_csv(f"{prefix}{file}", column, value)
    return str(prefix)


def ngsim(tmp: Path, column: str = "", value: str = "") -> str:
    path = write_ngsim(tmp / "ngsim.csv", [
        {"id": 1, "cls": 2, "local_x_ft": 6.0, "y0_ft": 0.0, "v_ftps": 30.0, "length_ft": 15.0, "width_ft": 6.0,
         "frames": range(1, 40)},
        {"id": 2, "cls": 2, "local_x_ft": 18.0, "y0_ft": 50.0, "v_ftps": 30.0, "length_ft": 15.0, "width_ft": 6.0,
         "frames": range(1, 40)}])
    if column:
        _edit_csv(path, column, value)
    return str(path)


def smarts(tmp: Path, last_time_s: float) -> str:
    trajectory = [(1, 0.1 * k, 1.0 * k, 0.0, -math.pi / 2, 10.0, 0) for k in range(20)]
    return str(write_shf(tmp / "history.shf", [(1, 2, 4.5, 1.8, 1.5, 0)],
                         trajectory + [(1, last_time_s, 30.0, 0.0, -math.pi / 2, 10.0, 0)]))


def user_folder(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    (path / "notes.txt").write_text(MINE)
    return path


def conplan_recording(path: Path) -> Path:
    """A folder holding only what a conversion writes (as an earlier `convert` left it)."""
    path.mkdir(parents=True)
    for name in ("recording.json", "log.parquet", "map.net.xml", "quality.json"):
        (path / name).write_text("{}")
    return path


def results(tmp: Path, files: dict[str, object] | None = None, keep_episodes: bool = True) -> Path:
    """A results directory of two episodes; ``files`` adds episode files (name -> JSON content)."""
    out = write_results(tmp / "res", [row("A", "pdm", "replay", 0), error_row("B", "pdm", "replay", 0)])
    for name, content in (files or {}).items():
        (out / "episodes" / name).write_text(json.dumps(content))
    if not keep_episodes:
        for f in (out / "episodes").iterdir():
            f.unlink()
        (out / "episodes").rmdir()
    return out


def checkpoint(tmp: Path, edit: Callable[[dict], None]) -> str:
    """A small checkpoint of the collision variant, changed by ``edit`` before it is saved."""
    import torch

    from planner.checkpoint import planner_payload, save_checkpoint
    from planner.dataset import DataConfig
    from planner.model import ConstraintPlanner, ModelConfig

    torch.manual_seed(0)
    payload = planner_payload(ConstraintPlanner(ModelConfig(hidden=8)), "collision", DataConfig())
    edit(payload)
    return str(save_checkpoint(tmp / "bad.pt", payload))


FIRST_WEIGHT = "subgraph.encoders.0.0.weight"


def _set(*keys, value):
    def edit(d):
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value(d[keys[-1]]) if callable(value) else value
    return edit


def _drop(*keys):
    def edit(d):
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]
    return edit


def _nan(weight):
    weight = weight.clone()
    weight.view(-1)[3] = float("nan")
    return weight


# ------------------------------------------------------------------------------------ table

@dataclass(frozen=True)
class Case:
    """``argv(tmp)`` writes the input under ``tmp`` and returns the command line; the command must
    exit with ``code`` and print every one of ``words`` (on stderr); ``kept(tmp)`` must hold after."""

    id: str
    argv: Callable[[Path], list[str]]
    code: int
    words: tuple[str, ...]
    kept: Callable[[Path], bool] | None = None
    patch: Callable[[pytest.MonkeyPatch], None] | None = None


def _scenario(tmp: Path) -> list[str]:
    return ["--cache", str(tmp / "cache"), "run", "--scenario", "tiny-cross/v00_WE@1.0"]


def _eval(tmp: Path, *more: str, out: Path | None = None) -> list[str]:
    return ["--cache", str(tmp / "cache"), "eval", "--scenarios", "tiny", "--planners", "pdm",
            "--out", str(out or tmp / "out"), *more]


def _no_ray(monkeypatch: pytest.MonkeyPatch) -> None:
    import importlib.util

    find = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else find(name, *a))


def _notes_kept(folder: str) -> Callable[[Path], bool]:
    return lambda tmp: (tmp / folder / "notes.txt").read_text() == MINE


def _parquet_rows(tmp: Path) -> int:
    return len(pd.read_parquet(tmp / "res" / "episodes.parquet"))


CASES = [
    # 1. outputs never destroy what conplan did not write
    Case("convert into a folder of the user's",
         lambda t: ["convert", "highd", "--recording", highd(t), "--out", str(user_folder(t / "mine"))],
         2, ("mine", "'notes.txt'", "never replaces files it did not write"), _notes_kept("mine")),
    Case("convert --force into a folder of the user's",
         lambda t: ["convert", "highd", "--recording", highd(t), "--out", str(user_folder(t / "mine")), "--force"],
         2, ("'notes.txt'",), _notes_kept("mine")),
    Case("convert into the folder of its input",
         lambda t: ["convert", "highd", "--recording", highd(t), "--out", str(t / "data"), "--force"],
         2, ("input", "data/01 inside it"), lambda t: (t / "data" / "01_tracks.csv").is_file()),
    Case("convert ind with its map in --out",
         lambda t: ["convert", "ind", "--recording", str(write_ind(t / "ind", standard_ind_tracks())), "--map",
                    str(user_folder(t / "out") / "map.net.xml"), "--out", str(t / "out")],
         2, ("input", "map.net.xml")),
    Case("convert --out an existing file",
         lambda t: ["convert", "highd", "--recording", highd(t), "--out", str(user_folder(t / "d") / "notes.txt")],
         2, ("--out", "is a file"), _notes_kept("d")),
    Case("convert over conplan's recording without --force",
         lambda t: ["convert", "highd", "--recording", highd(t), "--out", str(conplan_recording(t / "rec"))],
         2, ("rec", "--force"), lambda t: (t / "rec" / "recording.json").read_text() == "{}"),
    Case("eval over a parquet without episode files",
         lambda t: _eval(t, out=results(t, keep_episodes=False)),
         2, ("res", "episodes.parquet without episode files", "--resume"), lambda t: _parquet_rows(t) == 2),
    Case("eval into a folder of the user's",
         lambda t: _eval(t, out=user_folder(t / "mine")), 2, ("'notes.txt'",), _notes_kept("mine")),
    Case("eval --out an existing file",
         lambda t: _eval(t, out=user_folder(t / "d") / "notes.txt"), 2, ("--out", "is a file"), _notes_kept("d")),
    Case("report into a folder of the user's",
         lambda t: ["report", str(results(t)), "--out", str(user_folder(t / "mine"))],
         2, ("'notes.txt'",), _notes_kept("mine")),
    Case("train into a folder of the user's",
         lambda t: ["train", "--variant", "baseline", "--data", "tiny", "--out", str(user_folder(t / "mine"))],
         2, ("'notes.txt'",), _notes_kept("mine")),
    Case("experiment into a folder of the user's",
         lambda t: ["experiment", "--no-doc", "--out", str(user_folder(t / "mine"))],
         2, ("'notes.txt'",), _notes_kept("mine")),
    Case("scenarios author into a folder of the user's",
         lambda t: ["scenarios", "author", "--net", str(user_folder(t / "n") / "notes.txt"), "--random-trips",
                    "--duration", "10", "--out", str(user_folder(t / "mine"))],
         2, ("'notes.txt'",), _notes_kept("mine")),

    # 2. the results store is the episode files
    Case("table of an episode file holding {}", lambda t: ["table", str(results(t, {"x.json": {}}))],
         2, ("x.json", "field 'key'", "missing")),
    Case("table of an episode file that is a list", lambda t: ["table", str(results(t, {"x.json": [1, 2]}))],
         2, ("x.json", "a JSON object", "a JSON list")),
    Case("table of an episode file with a wrong type",
         lambda t: ["table", str(results(t, {"x.json": {**row("C", "pdm", "replay", 0), "collision": "yes"}}))],
         2, ("x.json", "field 'collision'", "true or false", '"yes"')),
    Case("table of two files of one key with other values",
         lambda t: ["table", str(results(t, {"copy.json": {**row("A", "pdm", "replay", 0), "progress": 0.5}}))],
         2, ("copy.json", "one row per episode key", "A__pdm__replay__s0")),
    Case("table of a corrupt parquet alone",
         lambda t: ["table", str(_corrupt_index(results(t, keep_episodes=False)))], 2, ("episodes.parquet", "Parquet")),
    Case("report of a truncated parquet alone",
         lambda t: ["report", str(_truncated_index(results(t, keep_episodes=False)))],
         2, ("episodes.parquet", "Parquet")),

    # 3. converters refuse garbage, naming the file, the column and the line
    Case("highD tracks cut inside the last line",
         lambda t: ["convert", "highd", "--recording", _cut_then(highd(t), "_tracks.csv", 4), "--out", str(t / "o")],
         2, ("01_tracks.csv", "line break", "cut short")),
    Case("NGSIM cut inside a number of the last line",
         lambda t: ["convert", "ngsim", "--csv", _cut_then(ngsim(t), "", 17), "--net", "n.net.xml", "--out",
                    str(t / "o")], 2, ("ngsim.csv", "line 79", "cut short")),
    Case("highD frame rate of 0.01 Hz",
         lambda t: ["convert", "highd", "--recording", highd(t, "_recordingMeta.csv", "frameRate", "0.01"),
                    "--out", str(t / "o")], 2, ("01_recordingMeta.csv", "field 'frameRate'", "at least 1 Hz", "0.01")),
    Case("highD frame rate of 1e9 Hz",
         lambda t: ["convert", "highd", "--recording", highd(t, "_recordingMeta.csv", "frameRate", "1e9"),
                    "--out", str(t / "o")], 2, ("field 'frameRate'", "at most 1000 Hz")),
    Case("highD negative width in the tracks file",
         lambda t: ["convert", "highd", "--recording", highd(t, "_tracks.csv", "width", "-4.5"), "--out", str(t / "o")],
         2, ("01_tracks.csv", "field 'width'", "positive", "-4.5 on line 2")),
    Case("highD x of 1e30",
         lambda t: ["convert", "highd", "--recording", highd(t, "_tracks.csv", "x", "1e30"), "--out", str(t / "o")],
         2, ("01_tracks.csv", "field 'x'", "at most 1e+06 m", "line 2")),
    Case("highD speed of 500 m/s",
         lambda t: ["convert", "highd", "--recording", highd(t, "_tracks.csv", "xVelocity", "500"), "--out",
                    str(t / "o")], 2, ("field 'xVelocity'", "at most 100 m/s")),
    Case("NGSIM negative Global_Time",
         lambda t: ["convert", "ngsim", "--csv", ngsim(t, "Global_Time", "-1000"), "--net", "n.net.xml",
                    "--out", str(t / "o")], 2, ("ngsim.csv", "field 'Global_Time'", "at least 0", "line 2")),
    Case("NGSIM negative width",
         lambda t: ["convert", "ngsim", "--csv", ngsim(t, "v_Width", "-6"), "--net", "n.net.xml", "--out",
                    str(t / "o")], 2, ("field 'v_Width'", "positive", "line 2")),
    Case("SMARTS sim_time of 1e7 s",
         lambda t: ["convert", "smarts", "--shf", smarts(t, 1e7), "--net", "n.net.xml", "--out", str(t / "o")],
         2, ("history.shf", "Trajectory.sim_time", "at most 86400 s", "row 21 of table Trajectory")),

    # 4. checkpoints checked before use, one message naming the file and the field
    *[Case(f"run with a checkpoint: {what}",
           lambda t, e=edit: [*_scenario(t), "--planner", "learned", "--checkpoint", checkpoint(t, e)],
           2, ("bad.pt", *words)) for what, edit, words in [
        ("a weight of the wrong shape", _set("model_state", FIRST_WEIGHT, value=lambda w: w[:, :3]),
         (f"model_state.{FIRST_WEIGHT}", f"shape (8, {NUM_FEATURES})", "shape (8, 3)")),
        ("a missing weight", _drop("model_state", FIRST_WEIGHT), (f"model_state.{FIRST_WEIGHT}", "missing")),
        ("a weight of another dtype", _set("model_state", FIRST_WEIGHT, value=lambda w: w.double()),
         ("torch.float32", "torch.float64")),
        ("NaN weights", _set("model_state", FIRST_WEIGHT, value=_nan), (f"model_state.{FIRST_WEIGHT}", "finite")),
        ("a weight the model does not have",
         lambda p: p["model_state"].__setitem__("extra.weight", p["model_state"][FIRST_WEIGHT]),
         ("model_state.extra.weight", "the model does not have")),
        ("a state that is not a dict", _set("model_state", value=[1, 2]), ("model_state", "a dict of tensors")),
        ("a config value of the wrong type", _set("model_config", "hidden", value="8"),
         ("model_config.hidden", "type int", "'8'")),
        ("a nested config value of the wrong type", _set("data_config", "vectorize", "history_steps", value=1.5),
         ("data_config.vectorize.history_steps", "type int")),
        ("an unknown config key", _set("model_config", "wings", value=2), ("model_config.wings", "unknown key")),
        ("a config value its dataclass refuses", _set("model_config", "hidden", value=0), ("model_config", "hidden")),
        ("a bad variant", _set("variant", value="fancy"), ("field 'variant'", "collision+offroad+stuck")),
    ]],
    Case("eval with a NaN checkpoint, before any episode",
         lambda t: [*_eval(t, "--checkpoint", f"m={checkpoint(t, _set('model_state', FIRST_WEIGHT, value=_nan))}"),
                    "--planners", "learned:m"],
         2, ("bad.pt", "finite"), lambda t: not (t / "out" / "episodes").exists()),

    # 5. every argument checked up front
    Case("run --planner misspelt", lambda t: [*_scenario(t), "--planner", "pdmm"], 2, ("--planners", "pdmm", "idm")),
    Case("run --planner learned without --checkpoint", lambda t: [*_scenario(t), "--planner", "learned"],
         2, ("--checkpoint",)),
    Case("run --checkpoint without --planner learned",
         lambda t: [*_scenario(t), "--planner", "pdm", "--checkpoint", checkpoint(t, lambda p: None)],
         2, ("--checkpoint", "--planner learned")),
    Case("run --replan-period 0.15", lambda t: [*_scenario(t), "--replan-period", "0.15"],
         2, ("--replan-period", "multiple of 0.1")),
    Case("run --replan-period nan", lambda t: [*_scenario(t), "--replan-period", "nan"], 2, ("--replan-period", "finite")),
    Case("run --seed huge", lambda t: [*_scenario(t), "--seed", str(2**40)], 2, ("--seed", "2147483647")),
    Case("run --seed -1", lambda t: [*_scenario(t), "--seed", "-1"], 2, ("--seed", "from 0")),
    Case("run --fcd in a folder that does not exist", lambda t: [*_scenario(t), "--fcd", str(t / "no" / "x.xml")],
         2, ("--fcd", "existing folder")),
    Case("run --json in a folder that does not exist", lambda t: [*_scenario(t), "--json", str(t / "no" / "m.json")],
         2, ("--json", "existing folder")),
    Case("run --json without .json", lambda t: [*_scenario(t), "--json", str(t / "m.txt")], 2, ("--json", ".json")),
    Case("eval --planners misspelt", lambda t: [*_eval(t), "--planners", "idm,pdmm"], 2, ("pdmm",),
         lambda t: not (t / "out" / "episodes").exists()),
    Case("eval --planners with an unknown option", lambda t: [*_eval(t), "--planners", "pdm(nosuch=1)"],
         2, ("pdm(nosuch=1)", "nosuch"), lambda t: not (t / "out" / "episodes").exists()),
    Case("eval --workers 0", lambda t: _eval(t, "--workers", "0"), 2, ("--workers", "at least 1")),
    Case("eval --replan-period 0.05", lambda t: _eval(t, "--replan-period", "0.05"), 2, ("--replan-period",)),
    Case("eval --time-limit -5", lambda t: _eval(t, "--time-limit", "-5"), 2, ("--time-limit", ">= 0")),
    Case("eval --seeds -1", lambda t: _eval(t, "--seeds", "-1"), 2, ("--seeds",)),
    Case("eval --seeds huge", lambda t: _eval(t, "--seeds", f"0-{2**40}"), 2, ("--seeds", "2147483647")),
    Case("eval --backend ray without Ray", lambda t: _eval(t, "--backend", "ray"), 2, ("--backend", "Ray installed"),
         patch=_no_ray),
    Case("train --model-option nosuch=1",
         lambda t: ["train", "--variant", "baseline", "--data", "tiny", "--out", str(t / "r"), "--model-option", "nosuch=1"],
         2, ("--model-option", "basis_from_controls")),
    Case("train --model-option hidden=0",
         lambda t: ["train", "--variant", "baseline", "--data", "tiny", "--out", str(t / "r"), "--model-option", "hidden=0"],
         2, ("--model-option", "hidden=", "bad ModelConfig")),
    Case("scenarios build --families nosuch", lambda t: ["--cache", str(t), "scenarios", "build", "--families", "nosuch"],
         2, ("family", "nosuch", "tiny")),
    Case("render --out x.txt", lambda t: ["render", "--episode", f"{t}:k", "--out", str(t / "x.txt")],
         2, ("--out", ".gif or .png")),
    Case("render --every 0", lambda t: ["render", "--episode", f"{t}:k", "--out", str(t / "x.gif"), "--every", "0"],
         2, ("--every",)),
    Case("report --snapshots -1", lambda t: ["report", str(t), "--snapshots", "-1"], 2, ("--snapshots",)),
    Case("an unknown option", lambda t: ["table", str(t), "--colour"], 2, ("unrecognized arguments: --colour",)),
]


def _cut_then(prefix_or_path: str, suffix: str, nbytes: int) -> str:
    _cut(f"{prefix_or_path}{suffix}", nbytes)
    return prefix_or_path


def _corrupt_index(out: Path) -> Path:
    (out / "episodes.parquet").write_bytes(b"PAR1 this is not a parquet file")
    return out


def _truncated_index(out: Path) -> Path:
    _cut(out / "episodes.parquet", 100)
    return out


def run_cli(argv: list[str]) -> int:
    """``conplan ARGV``'s exit status (argparse's refusals exit through SystemExit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_a_mistake_is_one_error_line_and_loses_nothing(case: Case, tmp_path, capsys, monkeypatch):
    argv = case.argv(tmp_path)
    if case.patch is not None:
        case.patch(monkeypatch)
    code = run_cli(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("conplan: error:")]
    assert code == case.code, err
    assert len(lines) == 1 and "Traceback" not in err, err
    for word in case.words:
        assert word in lines[0], f"{word!r} not in: {lines[0]}"
    if case.kept is not None:
        assert case.kept(tmp_path), "the command lost something"


# ------------------------------------------------------------------ more than one error line

@pytest.mark.sumo
def test_a_batch_whose_every_episode_failed_exits_1(tiny_cache, tmp_path, capsys):
    argv = ["--cache", str(tiny_cache), "eval", "--scenarios", "tiny-cross/v00_WE@1.0", "--planners",
            "constant-velocity", "--traffic", "replay", "--time-limit", "0.000001", "--out", str(tmp_path / "o")]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "conplan: error: every episode failed" in err and "EpisodeTimeout" in err
    assert len(pd.read_parquet(tmp_path / "o" / "episodes.parquet")) == 1  # the error row is kept


@pytest.mark.sumo
def test_run_takes_a_shipped_variant_as_demo_names_it(tiny_cache, capsys):
    assert main(["--cache", str(tiny_cache), "run", "--scenario", "tiny-cross/v00_WE@1.0", "--planner",
                 "learned:baseline"]) == 0
    assert "progress" in capsys.readouterr().out


@pytest.mark.sumo
def test_convert_force_replaces_conplan_recording_and_nothing_else(tmp_path):
    prefix = highd(tmp_path)
    out = tmp_path / "cache" / "highd" / "h01"
    assert main(["convert", "highd", "--recording", prefix, "--out", str(out), "--split", "test"]) == 0
    assert main(["convert", "highd", "--recording", prefix, "--out", str(out), "--split", "val", "--force"]) == 0
    assert json.loads((out / "recording.json").read_text())["meta"]["split"] == "val"
    assert sorted(p.name for p in out.parent.iterdir()) == ["h01"]  # no staging or old copy left beside it


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def _alive(pids: list[int]) -> list[int]:
    return [pid for pid in pids if Path(f"/proc/{pid}").exists()
            and "zombie" not in Path(f"/proc/{pid}/status").read_text()]


def _batch_under_way(cache: Path, out: Path) -> tuple[subprocess.Popen, list[int]]:
    """A 20-episode batch on two worker processes (replay once, reactive Krauss drivers under four
    seeds), once its first episode is written; and its workers."""
    cmd = [sys.executable, "-m", "eval.cli", "--cache", str(cache), "eval", "--scenarios",
           "tiny-cross/v00_WE@1.0,tiny-cross/v02_EW@2.0", "--planners", "idm,pdm", "--seeds", "0-3", "--workers", "2",
           "--car-follow-model", "Krauss", "--out", str(out)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not list((out / "episodes").glob("*.json")) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    return proc, _children(proc.pid)


@pytest.mark.sumo
def test_sigterm_stops_workers_at_once_keeps_finished_episodes_and_writes_the_index(tiny_cache, tmp_path):
    out = tmp_path / "out"
    proc, workers = _batch_under_way(tiny_cache, out)
    proc.send_signal(signal.SIGTERM)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 10, "the batch did not stop at once"
    assert proc.returncode == 128 + signal.SIGTERM
    assert b"Traceback" not in err and b"BrokenPipe" not in err, err.decode()
    finished = list((out / "episodes").glob("*.json"))
    assert 1 <= len(finished) < 20
    assert len(pd.read_parquet(out / "episodes.parquet")) == len(finished)
    time.sleep(0.5)
    assert len(workers) >= 2 and not _alive(workers), "workers outlived the batch"


@pytest.mark.sumo
def test_workers_of_a_batch_killed_outright_die_with_it(tiny_cache, tmp_path):
    proc, workers = _batch_under_way(tiny_cache, tmp_path / "out")
    proc.kill()
    proc.wait()
    time.sleep(1.0)
    assert len(workers) >= 2 and not _alive(workers), "workers outlived the batch"


def test_a_reader_that_goes_away_is_not_an_error(tmp_path):
    out = results(tmp_path)
    proc = subprocess.Popen([sys.executable, "-m", "eval.cli", "table", str(out)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # as `conplan table DIR | head -0` does
    err = proc.stderr.read()
    proc.wait(timeout=60)
    assert err == b"", err.decode()
    assert proc.returncode == 128 + signal.SIGPIPE


def test_argument_checks_use_the_simulation_step():
    from bridge.session import STEP_S
    from eval import cli_args

    assert cli_args.STEP_S == STEP_S
