import pytest

from bridge.session import SumoOptions, SumoSession, sumo_command


def test_command_has_the_fixed_evaluation_options(tmp_path):
    cmd = sumo_command(tmp_path / "x.net.xml", SumoOptions(seed=7, step_s=0.1, begin_s=3.0))
    joined = " ".join(cmd)
    for option in ("--seed 7", "--collision.action warn", "--collision.mingap-factor 0",
                   "--collision.check-junctions true", "--time-to-teleport -1", "--step-length 0.1",
                   "--begin 3.000", "--carfollow.model IDM"):
        assert option in joined
    assert "--fcd-output" not in cmd


def test_command_adds_fcd_output(tmp_path):
    cmd = sumo_command(tmp_path / "x.net.xml", SumoOptions(fcd_file=tmp_path / "fcd.xml"))
    assert cmd[cmd.index("--fcd-output") + 1] == str(tmp_path / "fcd.xml")


@pytest.mark.sumo
def test_session_closes_on_error_and_records_the_version(tiny_net):
    with pytest.raises(ZeroDivisionError, match="planner failed"):
        with SumoSession(tiny_net) as session:
            assert session.version.startswith("SUMO 1.28")
            raise ZeroDivisionError("a planner failed")
    with SumoSession(tiny_net) as session:  # would fail if the first one were still open
        session.api.simulationStep()
    assert session.api is None


@pytest.mark.sumo
def test_one_session_per_process(tiny_net):
    with SumoSession(tiny_net):
        with pytest.raises(RuntimeError, match="already open"):
            with SumoSession(tiny_net):
                pass
