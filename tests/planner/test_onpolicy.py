import numpy as np
import pytest
import torch

from planner.checkpoint import load_checkpoint
from planner.dataset import DataConfig
from planner.labels import SAFE, VIOLATING
from planner.losses import LossWeights, total_loss
from planner.model import ConstraintPlanner, ModelConfig
from planner.onpolicy import OnPolicyConfig, collect
from planner.scene import DT_S
from planner.train import TrainConfig, interleave, label_batch, onpolicy_batches, train
from planner.variants import label_kinds

KINDS = label_kinds("collision+offroad+stuck")


def test_interleave_spreads_the_extra_items_evenly_and_keeps_both_orders():
    assert interleave([1, 2, 3, 4], ["a", "b"]) == [1, 2, "a", 3, 4, "b"]
    assert interleave([1, 2], []) == [1, 2]
    assert interleave([1], ["a", "b", "c"]) == [1, "a", "b", "c"]


def test_onpolicy_config_checks_its_values():
    assert OnPolicyConfig(epochs=(2, 4)).collects_after(1) and not OnPolicyConfig(epochs=(2, 4)).collects_after(2)
    for bad in ({"epochs": (0,)}, {"share": -0.1}, {"drive_s": 0.0}, {"stop_outside_m": 0.0}):
        with pytest.raises(ValueError):
            OnPolicyConfig(**bad)


@pytest.fixture(scope="module")
def drives(tiny_recording):
    """An untrained model's drives of the tiny scenarios: it leaves its lane, so there is much to label."""
    torch.manual_seed(0)
    model = ConstraintPlanner(ModelConfig())
    pairs = [(tiny_recording, sc) for sc in tiny_recording.scenarios[:6]]
    ds, counts = collect(model, pairs, DataConfig(), KINDS, OnPolicyConfig(epochs=(1,)), "test")
    return model, pairs, ds, counts


@pytest.mark.sumo
def test_collected_scenes_are_where_the_model_drove_and_hold_both_labels(drives):
    model, pairs, ds, counts = drives
    assert ds is not None and counts["samples"] == len(ds) > 0
    assert counts["plans"] >= len(ds)
    # The scenes are the model's own states: the ego is not where the log has it.
    log = pairs[0][0].log
    egos = log[log["agent_id"].isin({sc.ego_id for _, sc in pairs})]
    logged_xy = {}
    for t, x, y in egos[["t", "x", "y"]].itertuples(index=False):
        logged_xy.setdefault(round(float(t), 1), []).append((x, y))
    off = [min(np.hypot(*(pose[:2] - np.asarray(xy))) for xy in logged_xy[round(float(t), 1)])
           for pose, t in zip(ds.a["ego_pose"], ds.a["time_s"], strict=True)]
    assert max(off) > 0.5
    # The collecting model, labelling its own candidates again, finds a violator and a safe one in
    # every scene (the scenes of one class were left out).
    batch = ds.batch(range(len(ds)))
    with torch.inference_mode():
        labels, _ = label_batch(model(batch.inputs), batch, KINDS)
    assert ((labels == VIOLATING).any(dim=1) & (labels == SAFE).any(dim=1)).all()
    # Samples come every 0.5 s of a drive.
    steps = np.round(np.diff(np.sort(ds.a["time_s"])) / DT_S)
    assert set(steps[steps > 0].tolist()) <= set(range(5, 1000, 5)) | {0}


@pytest.mark.sumo
def test_onpolicy_batches_train_the_constraint_head_and_not_the_imitation_heads(drives):
    model, _, ds, _ = drives
    batch = ds.batch(range(min(8, len(ds))))
    model.train()
    out = model(batch.inputs)
    labels, _ = label_batch(out, batch, KINDS)
    loss, parts = total_loss(out, batch.inputs, batch.gt, labels, LossWeights(), True, imitation=False)
    assert set(parts) <= {"constraint", "node_completion"} and "constraint" in parts
    model.zero_grad(set_to_none=True)
    loss.backward()
    assert model.target_head[0].weight.grad is None
    grads = [p.grad for name, p in model.named_parameters() if name.startswith("constraint")]
    assert grads and all(g is not None for g in grads)
    gen = torch.Generator().manual_seed(0)
    drawn = onpolicy_batches([ds], logged_batches=8, share=0.25, batch_size=4, generator=gen)
    assert len(drawn) == 2 and all(d is ds and not imitation and len(idx) == 4 for d, idx, imitation in drawn)
    assert onpolicy_batches([], 8, 0.25, 4, gen) == []


@pytest.mark.sumo
@pytest.mark.slow
def test_a_resumed_onpolicy_run_repeats_the_uninterrupted_one(tmp_path, tiny_recording):
    pairs = [(tiny_recording, sc) for sc in tiny_recording.scenarios[:3]]
    on = OnPolicyConfig(epochs=(1,), share=0.5)

    def cfg(name, epochs, onpolicy=on, resume=None):
        return TrainConfig(out_dir=str(tmp_path / name), epochs=epochs, batch_size=8, progress=False,
                           cache_dir=str(tmp_path / "cache"), resume=resume, onpolicy=onpolicy)

    whole = load_checkpoint(train(cfg("whole", 2), pairs).parent / "last.pt")
    assert (tmp_path / "whole" / "onpolicy-e01.npz").is_file()
    assert float(whole["metrics"]["train_onpolicy_constraint"]) > 0
    # Resumed after the collection, and from a run that never collected (it collects on resuming).
    train(cfg("part", 1), pairs)
    train(cfg("plain", 1, onpolicy=OnPolicyConfig()), pairs)
    assert not (tmp_path / "plain" / "onpolicy-e01.npz").exists()
    for name in ("part", "plain"):
        resumed = load_checkpoint(train(cfg(name, 2, resume=str(tmp_path / name / "last.pt")), pairs).parent / "last.pt")
        for k, v in whole["model_state"].items():
            assert torch.equal(v, resumed["model_state"][k]), (name, k)


def test_the_onpolicy_epochs_option_reads_a_comma_separated_list():
    import argparse

    from eval.cli_train import epoch_list

    assert epoch_list("2,4,6") == (2, 4, 6)
    for bad in ("", "0,2", "two"):
        with pytest.raises(argparse.ArgumentTypeError):
            epoch_list(bad)
