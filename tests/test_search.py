"""Decision-time search over a pointer policy (multiswipt.search): a planning view sees what its
UAVs see, the search flies the policy's own choice unless another's gain is clear, improves a
poor policy, and never reads the episode's future."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from multiswipt.config import scenario_from_dict
from multiswipt.envs.core import FleetCore
from multiswipt.search import SEARCH_LABEL, PolicySearch, learned_scores

POINTER = {
    "layout": {"kind": "blobs", "blob_counts": [6, 4, 3], "n_background": 2, "seed": 3},
    "fleet": {"n_uavs": 3},
    "observation": {"mode": "rich"},
    "action": {"mode": "velocity", "snap": "slot"},
    "physics": {"horizon_slots": 12},
}


def _core(**sections) -> FleetCore:
    return FleetCore(scenario_from_dict({**POINTER, **sections}))


def hover(core, obs: np.ndarray) -> np.ndarray:
    """A policy that always hovers: choice 0 scored highest."""
    scores = np.zeros((core.n_uavs, 1 + core.world.width), np.float32)
    scores[:, 0] = 1.0
    return scores


def episode(core: FleetCore, act, seed: int) -> float:
    """One episode's fleet return; ``act(obs, start)`` gives motions already coded."""
    obs, total, start = core.reset_seeded(seed), 0.0, np.ones(core.n_uavs, bool)
    while not core.world.done:
        obs, rewards, _, _ = core.step(act(obs, start), coded=True)
        total, start = total + float(rewards.sum()), None
    return total


def test_a_planning_view_sees_and_flies_what_its_uavs_would():
    core = _core()
    core.reset_seeded(4)
    for _ in range(3):  # a few slots in, so batteries, tasks and positions differ by UAV
        core.step(np.random.default_rng(1).uniform(-1, 1, (3, 1 + core.world.width)))
    rows = np.array([2, 0, 0, 1, 2])
    view = core.view(core.world.take(rows), rows)
    np.testing.assert_array_equal(view.observations(), core.observations()[rows])
    np.testing.assert_array_equal(view.choice_mask(), core.choice_mask()[rows])
    scores = np.random.default_rng(2).uniform(-1, 1, (3, 1 + core.world.width))
    np.testing.assert_array_equal(view.coded_motion(scores[rows]), core.coded_motion(scores)[rows])
    np.testing.assert_array_equal(view.cluster_ids, core.cluster_ids[rows])
    assert view.n_uavs == 5 and core.n_uavs == 3  # the core itself is untouched


def test_the_search_flies_the_choice_it_names_and_else_the_policys_own():
    core = _core()
    search = PolicySearch(core, hover, samples=4)
    obs, departed = core.reset_seeded(5), 0
    for _ in range(6):
        motions = search.act(obs)
        onehot = np.eye(1 + core.world.width, dtype=np.float32)[search.choices]
        np.testing.assert_array_equal(motions, core.coded_motion(onehot))
        same = search.choices == search.own
        policy = core.coded_motion(hover(core, obs))
        np.testing.assert_array_equal(motions[same], policy[same])
        assert (search.own == 0).all() and core.choice_mask()[np.arange(3), search.choices].all()
        departed += int((~same).sum())
        obs, *_ = core.step(motions, coded=True)
    assert departed > 0  # hovering is rarely the best move: the search leaves it


def test_the_search_lifts_a_policy_that_only_hovers_far_above_it():
    core = _core()
    alone = episode(core, lambda obs, start: core.coded_motion(hover(core, obs)), seed=6)
    search = PolicySearch(core, hover, samples=8)
    searched = episode(core, lambda obs, start: search.act(obs, episode_start=start), seed=6)
    assert alone > 0 and searched > 4 * alone  # 3292 -> 24483 here: the search serves
    assert (search.choices >= 0).all() and search.label == SEARCH_LABEL


def test_the_search_does_not_read_the_future_arrivals():
    # two worlds in the same state with the same task flags now but other arrivals later: the
    # search flies the same choice in both (it draws its own futures)
    core = _core()
    core.reset_seeded(3)
    obs = core.observations()
    first = PolicySearch(core, hover, samples=8).act(obs, episode_start=np.ones(3, bool))
    w = core.world
    w.redraw_arrivals(w.slot, np.random.default_rng(7).random((12, 3, w.width)))
    assert np.array_equal(w.tasks, w._task_plan[0])
    second = PolicySearch(core, hover, samples=8).act(obs, episode_start=np.ones(3, bool))
    np.testing.assert_array_equal(first, second)


def test_what_the_search_cannot_use_is_a_one_line_error():
    with pytest.raises(ValueError, match=r"action\.snap: slot"):
        PolicySearch(_core(action={"mode": "velocity"}), hover)
    with pytest.raises(ValueError, match=r"action\.residual: none"):
        PolicySearch(
            _core(action={"mode": "velocity", "snap": "slot", "residual": "triage"}), hover
        )
    two = SimpleNamespace(learners={"a": 1, "b": 2}, id_in_obs=False)
    with pytest.raises(ValueError, match=r"agent\.sharing: shared"):
        learned_scores(two)
    windowed = SimpleNamespace(config=SimpleNamespace(window=31))
    one = SimpleNamespace(learners={"a": windowed}, id_in_obs=False)
    with pytest.raises(ValueError, match=r"window: 1"):
        learned_scores(one)


@pytest.mark.slow  # a tiny run trained, then evaluated with the search
def test_evaluate_search_flies_a_trained_fleet_with_no_rule_inside(tmp_path, monkeypatch):
    import json

    from multiswipt.orchestration.run.evaluate import evaluate_run
    from tests.test_rule_free import _calls_of_a_run

    calls, metrics = _calls_of_a_run(tmp_path, False, monkeypatch)  # the rules, spied on
    assert sum(calls.values()) == 0
    (run_dir,) = (tmp_path / "runs").iterdir()
    out = evaluate_run(run_dir, episodes=2, search=3)
    assert sum(calls.values()) == 0, dict(calls)  # the search computed no rule either
    result = json.loads((out / "evaluation.json").read_text())
    found = result["search"]
    assert found["samples"] == 3 and found["label"] == f"sac {SEARCH_LABEL}"
    assert len(found["fleet"]["episode_returns"]) == 2
    assert set(result["margins_search"]) == {"hover"}
    diff = found["fleet"]["return"] - result["baselines"]["hover"]["fleet"]["return"]
    assert result["margins_search"]["hover"]["return"] == pytest.approx(diff)
    # the same search as an option of Fleet.act, on the env that fleet.env() made
    import multiswipt

    fleet = multiswipt.load(run_dir)
    with pytest.raises(RuntimeError, match=r"fleet\.env\(\)"):
        fleet.act({a: np.zeros(1) for a in fleet.agents}, search=3)
    env = fleet.env()
    obs, _ = env.reset(seed=10000)
    core, chosen = env.core, []
    while env.agents:
        acts = fleet.act(obs, search=3)
        choice = np.array([np.argmax(acts[a]) for a in fleet.agents])
        assert all(acts[a].sum() == 1.0 for a in fleet.agents)
        assert core.choice_mask()[np.arange(core.n_uavs), choice].all()
        chosen.append(choice)
        obs, *_ = env.step(acts)
    assert len(chosen) == core.scenario.physics.horizon_slots


@pytest.mark.slow
def test_evaluate_search_of_a_fleet_without_the_pointer_is_a_one_line_error(tmp_path):
    from tests.helpers import TINY, cli

    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    assert cli("run", path, "--out", tmp_path / "runs", "--quiet", "--no-plots").exit_code == 0
    (run_dir,) = (tmp_path / "runs").iterdir()
    res = cli("evaluate", run_dir, "--episodes", "1", "--search", "2", "--quiet")
    assert res.exit_code != 0
    assert res.stderr.strip() == (
        "error: --search: needs the pointer coding (action.snap: slot)"
    ), res.stderr
    assert not (run_dir / "evaluations").exists()  # nothing written


def test_search_demonstrates_its_own_choices():
    from multiswipt.demonstrations import play_demonstrations
    from multiswipt.envs.fleet_v0 import FleetEnv

    env = FleetEnv(scenario_from_dict(POINTER))
    made: list[PolicySearch] = []

    def teacher(core):
        made.append(PolicySearch(core, hover, samples=4))
        return made[-1]

    steps = play_demonstrations(env, "search", 1, train_seed=0, teacher=teacher)
    assert len(steps) == 12 and len(made) == 1
    core = env.core
    # each stored action is the one-hot pointer action of a valid choice; the search left hover
    picked = np.array([[np.argmax(a) for a in act.values()] for _, act, *_ in steps])
    assert ((picked >= 0) & (picked <= core.world.width)).all() and (picked > 0).any()
    with pytest.raises(ValueError, match="demo_policy"):
        play_demonstrations(env, "search", 1, train_seed=0)


def test_search_demonstrations_need_a_teacher_and_nothing_else_takes_one(tmp_path):
    from multiswipt.orchestration.errors import UserError
    from multiswipt.orchestration.run.plan import plan_run

    pointer = {**POINTER, "agent": {"algorithm": "sac", "hyperparameters": {"window": 1}}}

    def plan(**hp):
        data = {**pointer, "agent": {"algorithm": "sac", "hyperparameters": hp}}
        return plan_run(scenario_from_dict(data))

    with pytest.raises(UserError, match=r"^agent\.hyperparameters\.demo_policy: demonstrations"):
        plan(demonstrations="search")
    with pytest.raises(UserError, match=r"only demonstrations: search plays a policy"):
        plan(demonstrations="rollout", demo_policy=str(tmp_path))
    (tmp_path / "scenario.yaml").write_text("name: x\n")
    with pytest.raises(UserError, match=r"demo_samples: expected a whole number"):
        plan(demonstrations="search", demo_policy=str(tmp_path), demo_samples=0)


@pytest.mark.slow  # a rule-free run trained, then a second one on its search's episodes
def test_a_fleet_trained_on_its_teachers_search_computes_no_rule(tmp_path, monkeypatch):
    import yaml

    import multiswipt
    from tests.test_rule_free import _calls_of_a_run, _rule_free_file

    calls, _ = _calls_of_a_run(tmp_path, False, monkeypatch)
    (teacher,) = (tmp_path / "runs").iterdir()
    path = _rule_free_file(tmp_path, False)
    data = yaml.safe_load(path.read_text())
    data["agent"]["hyperparameters"].update(
        demonstrations="search",
        demo_policy=str(teacher),
        demo_episodes=2,
        demo_samples=2,
        demo_bc=1.0,
    )
    path.write_text(yaml.safe_dump(data))
    over = {"train.steps": 40, "train.eval_interval": 0, "train.checkpoint_interval": 0}
    outcome = multiswipt.run(path, over, out=tmp_path / "student", plots=False)
    assert sum(calls.values()) == 0, dict(calls)  # neither the search nor the student ran a rule
    m = outcome.metrics
    assert m["status"] == "done" and not m.get("rule_help")
    assert m["teacher"] == f"2 episodes of search over {teacher} in replay, cloned"
