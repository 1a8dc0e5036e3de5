"""The experiment's bookkeeping: which checkpoints, which datasets, how rows regroup, the page's
generated part."""

import pandas as pd
import pytest

from eval import experiment
from eval.experiment import BEGIN, END, dataset_of, find_checkpoints, paper_rows, write_doc
from sumo_scenarios.errors import DataError
from tests.eval.handmade import row


def test_runs_are_found_by_variant_and_seed(tmp_path):
    for name in ("baseline-s0", "collision+offroad-s3", "notavariant-s0", "collision-s1", "collision-s4"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "best.pt").write_bytes(b"x")
        if name != "collision-s4":  # still training: a best.pt but no stamp
            (tmp_path / name / "finished").write_text("epochs 8\n")
    (tmp_path / "collision-s2").mkdir()  # no best.pt yet
    found = find_checkpoints(tmp_path)
    assert sorted(found) == ["baseline-s0", "collision+offroad-s3", "collision-s1"]
    assert found["collision-s1"] == tmp_path / "collision-s1" / "best.pt"


def test_without_runs_the_shipped_checkpoints_are_seed_zero(tmp_path, monkeypatch):
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    (shipped / "baseline.pt").write_bytes(b"x")
    monkeypatch.setattr(experiment, "shipped_checkpoints", lambda: {"baseline": shipped / "baseline.pt"})
    assert find_checkpoints(tmp_path / "none") == {"baseline-s0": shipped / "baseline.pt"}
    monkeypatch.setattr(experiment, "shipped_checkpoints", lambda: {})
    with pytest.raises(DataError, match="best.pt"):
        find_checkpoints(tmp_path / "none")


def test_rows_regroup_by_dataset_and_training_seed():
    rows = pd.DataFrame([
        {**row("a", "learned:collision+offroad-s3", "replay", 0, family="trafficjams"), "recording_id": "jam-04"},
        {**row("b", "learned:baseline-s0", "reactive", 0, family="trafficjams"), "recording_id": "ngsim-i80-l07"},
        {**row("c", "pdm", "replay", 0, family="ind"), "recording_id": "ind-bendplatz-05"},
    ])
    out = paper_rows(rows)
    assert out["family"].tolist() == ["trafficjams", "ngsim-i80", "ind"]
    assert out["planner"].tolist() == ["collision+offroad", "baseline", "pdm"]
    assert out["seed"].tolist() == [3, 0, 0]
    assert rows["planner"].iloc[0] == "learned:collision+offroad-s3"  # the input is left as it was
    assert dataset_of("ind", "ind-heckstrasse-05") == "ind"


def test_the_generated_part_of_the_page_is_replaced_and_the_rest_kept(tmp_path):
    doc = tmp_path / "results.md"
    write_doc(doc, "first")
    assert doc.read_text() == f"# Results\n\n{BEGIN}\nfirst\n{END}\n"
    doc.write_text(doc.read_text().replace("# Results\n", "# Results\n\nWritten by hand.\n") + "\nAfter.\n")
    write_doc(doc, "second")
    text = doc.read_text()
    assert "first" not in text and f"{BEGIN}\nsecond\n{END}" in text
    assert text.startswith("# Results\n\nWritten by hand.\n") and text.endswith("\nAfter.\n")


def test_the_training_table_shows_each_checkpoints_epoch_and_validation_metrics(tmp_path):
    from eval.experiment import training_markdown
    from planner.checkpoint import planner_payload, save_checkpoint
    from planner.dataset import DataConfig
    from planner.model import ConstraintPlanner, ModelConfig

    model = ConstraintPlanner(ModelConfig(), use_constraint=False)
    path = save_checkpoint(tmp_path / "b.pt", planner_payload(
        model, "baseline", DataConfig(), epoch=1, train_config={"epochs": 3},
        metrics={"train_loss": 0.5, "val_ade_m": 1.234, "val_constraint_auroc": float("nan")}))
    lines = training_markdown({"baseline-s0": path}).splitlines()
    assert lines[2] == "| baseline-s0 | 2 of 3 | - | - | - | 0.500 | 1.23 | - | - | - | - |"


def _run(tmp_path, name: str, train_config: dict):
    from planner.checkpoint import planner_payload, save_checkpoint
    from planner.dataset import DataConfig
    from planner.model import ConstraintPlanner, ModelConfig

    model = ConstraintPlanner(ModelConfig(), use_constraint=False)
    return save_checkpoint(tmp_path / f"{name}.pt", planner_payload(model, "baseline", DataConfig(),
                                                                      train_config=train_config))


def test_training_differences_name_what_was_learned_otherwise(tmp_path):
    from eval.experiment import training_differences

    main = {"epochs": 8, "seed": 0, "out_dir": "a", "loss": {"heading": 1.0, "first_yaw": 1.0},
            "onpolicy": {"epochs": [], "share": 0.25}}
    same = _run(tmp_path, "same", {**main, "seed": 3, "out_dir": "b", "onpolicy": {"epochs": [], "share": 0.5}})
    longer = _run(tmp_path, "longer", {**main, "epochs": 16})
    older = _run(tmp_path, "older", {**main, "epochs": 16, "loss": {"first_yaw": 1.0}})
    policy = _run(tmp_path, "policy", {**main, "onpolicy": {"epochs": [2], "share": 0.25}})
    newer = _run(tmp_path, "newer", {**main, "loss": {**main["loss"], "end_heading": 0.0}})
    ref = _run(tmp_path, "main", main)
    assert training_differences(ref, same) == []  # seed, folder and unused on-policy settings do not count
    assert training_differences(ref, newer) == []  # a loss term added later at weight 0: the same loss
    assert training_differences(ref, longer) == ["epochs"]
    assert training_differences(ref, longer, allowed=("epochs",)) == []
    assert training_differences(ref, older, allowed=("epochs",)) == ["loss.heading"]  # absent: older code
    assert training_differences(ref, policy) == ["onpolicy.epochs"]


def test_the_training_table_says_which_runs_were_trained_otherwise(tmp_path):
    from eval.experiment import training_markdown

    main = {"epochs": 8, "loss": {"heading": 1.0}}
    text = training_markdown({"baseline-s0": _run(tmp_path, "a", main),
                              "baseline-s1": _run(tmp_path, "b", {**main, "seed": 1}),
                              "baseline-s2": _run(tmp_path, "c", {"epochs": 8})})
    assert "`baseline-s2` (loss.heading)" in text and "`baseline-s1`" not in text
