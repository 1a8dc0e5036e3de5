import pytest
import torch

from planner.checkpoint import load_checkpoint, planner_payload, release_checkpoint, save_checkpoint
from planner.dataset import DataConfig
from planner.kinematics import SMOOTHING_TAU_S
from planner.model import ConstraintPlanner, ModelConfig
from sumo_scenarios.errors import DataError

MARKER = "pickled-code-ran"


class _Exploit:
    """Unpickling this would create a marker file: the code a malicious checkpoint could run."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_checkpoint_round_trips(tmp_path):
    torch.manual_seed(0)
    cfg = ModelConfig(num_targets=7, node_completion=True)
    model = ConstraintPlanner(cfg)
    path = save_checkpoint(tmp_path / "m.pt", planner_payload(model, "collision", DataConfig(), epoch=3,
                                                              metrics={"val_ade_m": 1.5}))
    ck = load_checkpoint(path)
    assert ck["variant"] == "collision" and ck["epoch"] == 3 and ck["metrics"] == {"val_ade_m": 1.5}
    assert ModelConfig.from_dict(ck["model_config"]) == cfg
    assert DataConfig.from_dict(ck["data_config"]) == DataConfig()
    assert ck["versions"]["torch"] == torch.__version__
    again = ConstraintPlanner(ModelConfig.from_dict(ck["model_config"]))
    again.load_state_dict(ck["model_state"])
    for (name, a), (_, b) in zip(model.state_dict().items(), again.state_dict().items(), strict=True):
        assert torch.equal(a, b), name
    assert not list(tmp_path.glob(".*partial"))


def test_a_checkpoint_with_pickled_code_is_refused(tmp_path):
    marker = tmp_path / MARKER
    path = tmp_path / "evil.pt"
    torch.save({"format": "conplan-planner", "model_state": _Exploit(marker)}, path)
    with pytest.raises(DataError, match="weights_only"):
        load_checkpoint(path)
    assert not marker.exists()


def test_other_files_are_refused_with_the_field_named(tmp_path):
    path = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, path)
    with pytest.raises(DataError, match="format"):
        load_checkpoint(path)
    with pytest.raises(DataError, match="no such file"):
        load_checkpoint(tmp_path / "missing.pt")


def test_a_released_checkpoint_drops_the_optimiser_state_and_keeps_the_rest(tmp_path):
    torch.manual_seed(0)
    model = ConstraintPlanner(ModelConfig())
    opt = torch.optim.Adam(model.parameters())
    sum((p ** 2).sum() for p in model.parameters()).backward()
    opt.step()  # Adam now holds two moments per weight
    full = save_checkpoint(tmp_path / "best.pt", planner_payload(model, "collision", DataConfig(), epoch=2,
                                                                 optimizer_state=opt.state_dict()))
    released = release_checkpoint(full, tmp_path / "out" / "collision.pt")
    ck = load_checkpoint(released)
    assert "optimizer_state" not in ck and ck["epoch"] == 2 and ck["variant"] == "collision"
    for name, value in model.state_dict().items():
        assert torch.equal(ck["model_state"][name], value), name
    assert released.stat().st_size < 0.5 * full.stat().st_size


def test_a_checkpoint_without_fields_that_have_defaults_loads(tmp_path):
    payload = planner_payload(ConstraintPlanner(ModelConfig(hidden=8)), "baseline", DataConfig())
    del payload["model_config"]["smoothing_tau_s"], payload["data_config"]["vectorize"]["branch_length_m"]
    ck = load_checkpoint(save_checkpoint(tmp_path / "old.pt", payload))
    # A checkpoint from before the field trained with the paper's filter.
    assert ModelConfig.from_dict(ck["model_config"]) == ModelConfig(hidden=8, smoothing_tau_s=SMOOTHING_TAU_S)
