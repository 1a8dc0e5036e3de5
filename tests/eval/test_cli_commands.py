"""The command line end to end on the tiny family: what a user types, what they get."""

import json

import pytest

from eval.cli import build_parser, main

pytestmark = pytest.mark.sumo


def test_every_command_has_help():
    parser = build_parser()
    for argv in (["run", "--help"], ["scenarios", "list", "--help"], ["convert", "ind", "--help"]):
        with pytest.raises(SystemExit) as exit_info:
            parser.parse_args(argv)
        assert exit_info.value.code == 0


def test_run_prints_the_metrics_and_writes_json(tiny_cache, tiny_recording, tmp_path, capsys):
    scenario = tiny_recording.scenarios[0].id
    out = tmp_path / "m.json"
    code = main(["--cache", str(tiny_cache), "run", "--scenario", scenario, "--planner", "idm",
                 "--traffic", "reactive", "--json", str(out), "--fcd", str(tmp_path / "fcd.xml")])
    assert code == 0
    printed = capsys.readouterr().out
    assert "progress" in printed and "collision" in printed and scenario in printed
    row = json.loads(out.read_text())
    assert row["scenario_id"] == scenario and row["traffic"] == "reactive" and 0.0 <= row["progress"] <= 1.0
    assert "<fcd-export" in (tmp_path / "fcd.xml").read_text()[:2000]


def test_scenarios_list_shows_the_tiny_family(tiny_cache, tiny_recording, capsys):
    assert main(["--cache", str(tiny_cache), "scenarios", "list"]) == 0
    out = capsys.readouterr().out
    assert "tiny-cross" in out
    assert f"tiny train 0, val 0, test {len(tiny_recording.scenarios)}" in out


def test_scenarios_check_exits_non_zero_on_a_broken_recording(tiny_recording, tmp_path, capsys):
    import shutil

    assert main(["scenarios", "check", str(tiny_recording.root)]) == 0
    broken = tmp_path / "broken"
    shutil.copytree(tiny_recording.root, broken)
    (broken / "log.parquet").write_bytes(b"not parquet")
    assert main(["scenarios", "check", str(broken)]) == 1


def test_unknown_scenario_says_how_to_list_them(tiny_cache, capsys):
    code = main(["--cache", str(tiny_cache), "run", "--scenario", "nope/x@1.0", "--planner", "idm"])
    assert code == 2
    assert "conplan scenarios list" in capsys.readouterr().err


def test_convert_ind_writes_a_recording_and_prints_the_map_quality(tiny_net, tmp_path, capsys):
    from sumo_scenarios.recording import load_recording
    from tests.sumo_scenarios.convert.files import standard_ind_tracks, write_ind

    prefix = write_ind(tmp_path / "ind", standard_ind_tracks())
    out = tmp_path / "cache" / "ind" / "ind-07"
    assert main(["convert", "ind", "--recording", str(prefix), "--map", str(tiny_net), "--out", str(out),
                 "--split", "val"]) == 0
    printed = capsys.readouterr().out
    assert "inside" in printed and str(out) in printed
    rec = load_recording(out)
    assert rec.meta.split == "val" and rec.log["agent_id"].nunique() == len(standard_ind_tracks())


def test_train_options_reach_the_training_configuration(tmp_path, monkeypatch):
    import planner.train
    from eval.cli import main
    from eval.closed_loop_validation import ClosedLoopValidation

    seen = {}

    def fake(variant, seed, data, epochs, out_dir, closed_loop=None, data_config=None, **overrides):
        seen.update(variant=variant, data=data, closed_loop=closed_loop, data_config=data_config, **overrides)
        return tmp_path / "best.pt"

    monkeypatch.setattr(planner.train, "train_from_cli", fake)
    args = ["train", "--variant", "collision", "--data", "ind,trafficjams", "--out", str(tmp_path / "run"),
            "--recovery-fraction", "0.3", "--recovery-speed", "2", "--labels", "paper", "--no-oversample",
            "--loss-weight", "target_reach=1.5", "--loss-weight", "reward=0.5", "--obstacle-fraction", "0",
            "--model-option", "basis_from_controls=false", "--model-option", "num_targets=20",
            "--follow-candidate", "--onpolicy-epochs", "2,4", "--onpolicy-share", "0.5"]
    assert main(args) == 0
    assert seen["data_config"].vectorize.follow_candidate is True
    assert (seen["onpolicy"].epochs, seen["onpolicy"].share) == ((2, 4), 0.5)
    assert (seen["model"].basis_from_controls, seen["model"].num_targets, seen["model"].hidden) == (False, 20, 64)
    recovery = seen["data_config"].recovery
    assert (recovery.fraction, recovery.max_speed_change_mps) == (0.3, 2.0)
    assert seen["data_config"].obstacles.fraction == 0.0
    assert (seen["loss"].target_reach, seen["loss"].reward, seen["loss"].motion) == (1.5, 0.5, 1.0)
    assert seen["labels"] == "paper" and seen["oversample"] is False
    assert isinstance(seen["closed_loop"], ClosedLoopValidation)
    assert main(args[:5] + ["--out", str(tmp_path / "run2"), "--closed-loop", "none"]) == 0
    assert seen["closed_loop"] is None
