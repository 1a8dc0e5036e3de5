import csv
from dataclasses import replace

import numpy as np
import pytest
import torch

from planner.checkpoint import load_checkpoint
from planner.dataset import DataConfig, PlannerDataset, build_dataset
from planner.learned import LearnedPlanner
from planner.losses import LossWeights
from planner.recovery import RecoveryConfig
from planner.train import (
    DEPARTURE_WEIGHT,
    TURN_WEIGHT,
    TrainConfig,
    _check_same_loss,
    auroc,
    revalidate,
    sample_weights,
    train,
)
from sumo_scenarios.errors import DataError


def test_auroc_by_hand():
    assert auroc(np.array([0.1, 0.4, 0.35, 0.8]), np.array([0, 0, 1, 1])) == pytest.approx(0.75)
    assert auroc(np.array([0.5, 0.5]), np.array([0, 1])) == pytest.approx(0.5)
    assert np.isnan(auroc(np.array([0.5]), np.array([1])))


@pytest.mark.sumo
def test_samples_are_cached_by_content(tmp_path, tiny_recording):
    pairs = [(tiny_recording, sc) for sc in tiny_recording.scenarios[:2]]
    ds = build_dataset(pairs, DataConfig(), tmp_path)
    files = list(tmp_path.glob("samples-*.npz"))
    assert len(files) == 1 and len(ds) > 0
    again = build_dataset(pairs, DataConfig(), tmp_path)
    assert again.hash == ds.hash and np.array_equal(again.a["vectors"], ds.a["vectors"])
    other = build_dataset(pairs, DataConfig(sample_every_s=1.0), tmp_path)
    assert other.hash != ds.hash and len(other) < len(ds)
    assert (np.abs(ds.a["gt"][:, 0, 1]) < 1.0).all()  # the ego's future in its own frame starts ahead


def test_a_field_added_later_leaves_the_cache_key_as_it_was_at_its_default():
    from planner.dataset import hashed_config

    config = DataConfig()
    assert "follow_candidate" not in hashed_config(config)["vectorize"]  # caches and runs made before it stay valid
    follow = replace(config, vectorize=replace(config.vectorize, follow_candidate=True))
    assert hashed_config(follow)["vectorize"]["follow_candidate"] is True


@pytest.mark.sumo
def test_resumed_training_repeats_an_uninterrupted_run(tmp_path, tiny_recording):
    pairs = [(tiny_recording, sc) for sc in tiny_recording.scenarios[:2]]

    def cfg(name, epochs, resume=None):
        return TrainConfig(out_dir=str(tmp_path / name), epochs=epochs, batch_size=8, progress=False,
                           cache_dir=str(tmp_path / "cache"), resume=resume)

    whole = load_checkpoint(train(cfg("whole", 2), pairs).parent / "last.pt")
    train(cfg("part", 1), pairs)
    assert (tmp_path / "part" / "finished").read_text() == "epochs 1\n"
    resumed = load_checkpoint(train(cfg("part", 2, resume=str(tmp_path / "part" / "last.pt")), pairs).parent / "last.pt")
    assert resumed["epoch"] == 1
    for k, v in whole["model_state"].items():
        assert torch.equal(v, resumed["model_state"][k]), k
    rows = list(csv.DictReader(open(tmp_path / "part" / "metrics.csv")))
    assert [r["epoch"] for r in rows] == ["0", "1"]
    assert (tmp_path / "part" / "finished").read_text() == "epochs 2\n"


@pytest.mark.sumo
@pytest.mark.slow
def test_training_lowers_the_loss_and_learns_the_constraints(tmp_path, tiny_recording):
    pairs = [(tiny_recording, sc) for sc in tiny_recording.scenarios]
    # Without speed perturbations: on the tiny family they make the labels vary more, and c's AUROC
    # takes longer to rise (0.89 after 16 epochs, 0.92 after 24). Without the control low-pass
    # (the default since the ninth round) it reaches 0.87 after 16 epochs: chance is 0.5.
    data = DataConfig(recovery=RecoveryConfig(max_speed_change_mps=0.0))
    config = TrainConfig(out_dir=str(tmp_path / "run"), variant="collision+offroad+stuck", epochs=16, batch_size=16,
                         progress=False, seed=0, data=data)
    best = train(config, pairs)  # validates on its own training samples
    rows = list(csv.DictReader(open(tmp_path / "run" / "metrics.csv")))
    assert len(rows) == 16
    assert float(rows[-1]["train_loss"]) < 0.8 * float(rows[0]["train_loss"])
    last = rows[-1]
    assert float(last["val_labelled_candidates"]) > 100
    assert float(last["val_constraint_auroc"]) > 0.85, last
    ck = load_checkpoint(best)
    assert ck["variant"] == "collision+offroad+stuck" and ck["metrics"]["val_score"] == ck["best_score"]
    LearnedPlanner(best)


def test_ego_history_dropout_flattens_only_the_ego_history_of_the_dropped_scenes():
    from planner.dataset import collate_inputs
    from planner.train import drop_ego_history
    from planner.vectorize import COS, SIN, SPEED, X0, Y1, vectorize
    from tests.planner.scenes import make_scene, straight_roadmap

    road = straight_roadmap()
    scenes = [vectorize(make_scene(road, ego=(20.0, -1.6, 0.2, 8.0), agents=[("lead", "car", 40.0, -1.6, 0.0, 3.0)]))
              for _ in range(2)]
    inp = collate_inputs(scenes)
    assert drop_ego_history(inp, 0.0, torch.Generator().manual_seed(0)) is inp
    out = drop_ego_history(inp, 0.999, torch.Generator().manual_seed(0))  # every scene dropped
    p_max = inp.polyline_mask.shape[1]
    ego = (inp.polyline_slot[inp.polyline] % p_max == 0).numpy()
    v, w = inp.vectors.numpy(), out.vectors.numpy()
    assert ego.sum() > 2 and np.abs(v[ego, X0:Y1 + 1]).max() > 1.0  # the ego moved over its history
    assert (w[ego, X0:Y1 + 1] == 0).all() and (w[ego, COS] == 1).all() and (w[ego, SIN] == 0).all()
    assert np.allclose(w[ego, SPEED], 8.0)
    np.testing.assert_array_equal(w[~ego], v[~ego])  # the other agents and the map are untouched


def test_departures_and_turns_are_drawn_more_often():
    gt = np.zeros((3, 30, 4), dtype=np.float32)
    gt[0, -1, :2] = [3.0, 0.0]  # moves 3 m from standstill: a departure
    gt[1, -1, :3] = [20.0, 5.0, 0.6]  # a turn
    gt[2, -1, :2] = [20.0, 0.0]  # straight on
    ds = PlannerDataset({"gt": gt, "ego_speed": np.array([0.0, 8.0, 8.0], dtype=np.float32),
                         "net_paths": np.asarray(["x"])})
    np.testing.assert_allclose(sample_weights(ds), [DEPARTURE_WEIGHT, TURN_WEIGHT, 1.0])


@pytest.mark.sumo
def test_the_closed_loop_best_epoch_is_best_pt_beside_the_open_loop_best(tmp_path, tiny_recording):
    pairs = [(tiny_recording, sc) for sc in tiny_recording.scenarios[:2]]
    scores = iter([0.1, 0.6, 0.3])
    driven = []

    def validator(checkpoint):  # stands in for eval.closed_loop_validation.ClosedLoopValidation
        driven.append(load_checkpoint(checkpoint)["epoch"])
        return {"score": next(scores), "success": 0.5}

    config = TrainConfig(out_dir=str(tmp_path / "run"), epochs=3, batch_size=8, progress=False,
                         closed_loop_every_epochs=1, cache_dir=str(tmp_path / "cache"))
    best = train(config, pairs, closed_loop=validator)
    assert driven == [0, 1, 2] and best == tmp_path / "run" / "best.pt"
    assert load_checkpoint(best)["epoch"] == 1 and load_checkpoint(best)["best_closed_loop_score"] == 0.6
    assert (tmp_path / "run" / "best_open_loop.pt").is_file()
    kept = sorted((tmp_path / "run").glob("epoch-*.pt"))
    assert [p.name for p in kept] == ["epoch-01.pt", "epoch-02.pt", "epoch-03.pt"]
    assert [load_checkpoint(p)["metrics"]["closed_loop_score"] for p in kept] == [0.1, 0.6, 0.3]
    rows = list(csv.DictReader(open(tmp_path / "run" / "metrics.csv")))
    assert [float(r["closed_loop_score"]) for r in rows] == [0.1, 0.6, 0.3]
    # Driven again (the planner now drives differently): the best is chosen anew, nothing trains.
    scores = iter([0.2, 0.1, 0.7])
    assert revalidate(tmp_path / "run", validator) == best
    assert driven == [0, 1, 2, 0, 1, 2]
    assert load_checkpoint(best)["epoch"] == 2 and load_checkpoint(best)["best_closed_loop_score"] == 0.7
    assert load_checkpoint(tmp_path / "run" / "last.pt")["best_closed_loop_score"] == 0.7
    assert [load_checkpoint(p)["metrics"]["closed_loop_score"] for p in kept] == [0.2, 0.1, 0.7]
    rows = list(csv.DictReader(open(tmp_path / "run" / "metrics.csv")))
    assert [float(r["closed_loop_score"]) for r in rows] == [0.2, 0.1, 0.7]
    with pytest.raises(DataError, match="epoch"):
        revalidate(tmp_path / "empty", validator)


@pytest.mark.sumo
def test_a_run_stopped_in_a_closed_loop_validation_resumes_that_epoch_and_drives_it(tmp_path, tiny_recording):
    pairs = [(tiny_recording, sc) for sc in tiny_recording.scenarios[:2]]
    driven = []

    def validator(checkpoint):
        driven.append(load_checkpoint(checkpoint)["epoch"])
        if driven == [0, 1]:
            raise KeyboardInterrupt  # the run is stopped while epoch 2 drives
        return {"score": 0.1 * len(driven)}

    config = TrainConfig(out_dir=str(tmp_path / "run"), epochs=3, batch_size=8, progress=False,
                         closed_loop_every_epochs=1, cache_dir=str(tmp_path / "cache"))
    with pytest.raises(KeyboardInterrupt):
        train(config, pairs, closed_loop=validator)
    assert load_checkpoint(tmp_path / "run" / "last.pt")["epoch"] == 0  # epoch 2 is not done
    train(replace(config, resume=str(tmp_path / "run" / "last.pt")), pairs, closed_loop=validator)
    assert driven == [0, 1, 1, 2]  # epoch 2 trained again and drove
    rows = list(csv.DictReader(open(tmp_path / "run" / "metrics.csv")))
    assert [r["epoch"] for r in rows] == ["0", "1", "2"]
    assert [float(r["closed_loop_score"]) for r in rows] == pytest.approx([0.1, 0.3, 0.4])
    assert load_checkpoint(tmp_path / "run" / "best.pt")["epoch"] == 2


def test_a_run_resumes_only_with_the_loss_it_began_with():
    before_round_eight = {k: v for k, v in vars(LossWeights()).items() if k != "first_yaw"}
    _check_same_loss("last.pt", before_round_eight, LossWeights(first_yaw=0.0))  # an absent term weighed 0
    with pytest.raises(DataError, match=r"train_config\.loss\.first_yaw.*--loss-weight first_yaw=0"):
        _check_same_loss("last.pt", before_round_eight, LossWeights())
