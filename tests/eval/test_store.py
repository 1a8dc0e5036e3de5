"""The results store: atomic episode files, consolidation in key order, steps round trips."""

import numpy as np
import pandas as pd
import pytest

from eval.store import EpisodeSteps, ResultsStore, top_attended_agents
from planner.plan import Plan
from sumo_scenarios.errors import DataError
from tests.eval.handmade import error_row, row


def test_episode_files_are_whole_and_temporary_files_are_ignored(tmp_path):
    store = ResultsStore(tmp_path)
    store.write_episode(row("B", "p", "replay", 0))
    store.write_episode(error_row("A", "p", "replay", 0))
    (store.episodes_dir / ".half-written.json.x.tmp").write_text('{"key": "broken"')  # a killed write
    assert sorted(r["status"] for r in store.finished().values()) == ["error", "ok"]
    assert [p.name for p in store.episodes_dir.glob("*.tmp")] == [".half-written.json.x.tmp"]  # none of ours


def test_consolidate_sorts_by_key_and_keeps_bools_with_gaps(tmp_path):
    store = ResultsStore(tmp_path)
    for r in (row("B", "p", "replay", 1), row("B", "p", "replay", 0), error_row("A", "p", "replay", 0)):
        store.write_episode(r)
    store.consolidate()
    df = pd.read_parquet(store.results_path)
    assert list(zip(df["scenario_id"], df["seed"], strict=True)) == [("A", 0), ("B", 0), ("B", 1)]
    assert df["collision"].isna().tolist() == [True, False, False]
    assert df["status"].tolist() == ["error", "ok", "ok"]


def test_load_without_results_names_the_directory(tmp_path):
    with pytest.raises(DataError, match=str(tmp_path)):
        ResultsStore(tmp_path).load()


def _plan(n: int, attention=None, ids=None) -> Plan:
    cand = np.zeros((n, 3, 4))
    cand[:, :, 0] = np.arange(3)
    return Plan.from_scores(cand, np.arange(n, dtype=float), np.ones(n), attention=attention, attention_ids=ids)


def test_top_attended_agents_skips_map_polylines_and_sorts_by_weight():
    plan = _plan(2, np.array([0.1, 0.5, 0.3, 0.1]), ("a1", "centre:L0", "a2", "a3"))
    assert top_attended_agents(plan, {"a1", "a2", "a3"}) == [("a2", 0.3), ("a1", 0.1)]
    assert top_attended_agents(_plan(2), {"a1"}) == []


def test_steps_round_trip_through_the_store(tmp_path):
    from bridge.metrics import EpisodeTrace

    trace = EpisodeTrace(dt_s=0.1, ego_states=np.ones((4, 4)), ego_size=np.array([4.5, 1.8]),
                         expert_states=np.ones((4, 4)), agent_ids=("a1", "a2"), agent_states=np.zeros((2, 4, 4)),
                         agent_valid=np.ones((2, 4), bool), agent_sizes=np.ones((2, 2)), ego_on_lane=np.ones(4, bool),
                         plan_steps=(1, 3))
    plans = [_plan(2, np.array([0.7, 0.3]), ("a2", "a1")), _plan(3)]
    steps = EpisodeSteps.from_episode(trace, plans, t0_s=5.0, plan_times_s=[0.002, 0.004])
    store = ResultsStore(tmp_path)
    store.write_steps("k", steps)
    back = store.read_steps("k")
    for name in EpisodeSteps.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(back, name), getattr(steps, name), err_msg=name)
    assert back.candidates.shape == (2, 3, 3, 4) and np.isnan(back.candidates[0, 2]).all()
    assert list(back.attention_ids[0]) == ["a2", "a1"] and list(back.attention_ids[1]) == ["", ""]
    table = pd.read_parquet(tmp_path / "steps" / "k.parquet")
    assert table["time_s"].tolist() == pytest.approx([5.0, 5.1, 5.2, 5.3])
    assert table["chosen"].tolist() == [-1, 1, -1, 2]
    assert table["planning_time_ms"].iloc[[1, 3]].tolist() == pytest.approx([2.0, 4.0])
    assert back.plan_index(0) is None and back.plan_index(2) == 0 and back.plan_index(3) == 1


def test_a_copied_episode_file_is_one_row_and_the_table_counts_it_once(tmp_path):
    from eval.aggregate import seed_metrics

    store = ResultsStore(tmp_path)
    rows = [row("A", "p", "replay", 0, success=True), row("B", "p", "replay", 0, success=False),
            row("C", "p", "replay", 0, success=False)]
    for r in rows:
        store.write_episode(r)
    key = rows[0]["key"]
    (store.episodes_dir / "copy of A.json").write_bytes((store.episodes_dir / f"{key}.json").read_bytes())
    df = store.load()
    assert len(df) == 3 and df["key"].is_unique
    assert seed_metrics(df)["success_pct"].iloc[0] == pytest.approx(100 / 3)


def test_resume_over_a_parquet_alone_keeps_every_row(tmp_path):
    store = ResultsStore(tmp_path)
    for r in (row("A", "p", "replay", 0), error_row("B", "p", "replay", 0)):
        store.write_episode(r)
    before = store.consolidate()
    for f in store.episode_files():
        f.unlink()
    with pytest.raises(DataError, match="without episode files"):
        store.prepare_run(resume=False)
    store.prepare_run(resume=True)
    assert sorted(store.finished()) == sorted(before["key"])
    pd.testing.assert_frame_equal(store.consolidate(), before, check_dtype=False)
