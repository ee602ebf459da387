"""Any MO-Gymnasium environment: encodings, derived supports, stochasticity, and each of six environments of
different kinds trained, saved, loaded and evaluated through the CLI and the Python API, and answered by
the dashboard's /distribution."""
from __future__ import annotations

import json
import math
from pathlib import Path

import mo_gymnasium
import numpy as np
import pytest
from gymnasium import spaces

import mocdqn
from mocdqn.cli import main as cli_main
from mocdqn.core import Support
from mocdqn.envs import GymTask, NoExactModel, TaskError
from mocdqn.envs.generic import derive_support, make_encoding, make_gym_task
from mocdqn.evaluation import TrainResult, evaluate
from mocdqn.learn.config import default_config
from mocdqn.training import train_run

# (id, what kind, objectives): tabular, Box observations, stochastic, Dict observations, 2 to 3 objectives,
# and one of the paper's ids (which keeps its exact model)
KINDS = [
    ("resource-gathering-v0", "grid, stochastic (enemies), 3 objectives", 3),
    ("four-room-v0", "grid with items, deterministic, 3 objectives", 3),
    ("fishwood-v0", "stochastic, 2 objectives, continuing (time-limited here)", 2),
    ("breakable-bottles-v0", "Dict observations, stochastic, an unbounded reward bound", 3),
    ("mo-mountaincar-v0", "continuous Box observations, random start", 3),
    ("deep-sea-treasure-concave-v0", "the paper's, with its exact model", 2),
]
FAST = ["--hidden", "32,32", "--learning-starts", "200", "--eval-every", "1000", "--eval-episodes", "3",
        "--batch-size", "32", "--n-envs", "4", "--targets-process", "off"]


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = cli_main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(("env_id", "kind", "d"), KINDS, ids=[k[0] for k in KINDS])
def test_each_environment_trains_saves_loads_evaluates_and_answers_the_dashboard(env_id, kind, d, tmp_path, capsys):
    out = tmp_path / "agents" / "run"
    utility = "weighted" if d == 3 else "product"
    code, text, err = run_cli(capsys, "train", env_id, "--utility", utility, "--steps", "2000", "--seed", "0",
                              "--out", str(out), "--no-progress", *FAST, "--horizon", "60")
    assert code == 0, err
    cfg = json.loads((out / "config.json").read_text())
    modelled = env_id == "deep-sea-treasure-concave-v0"
    if modelled:
        assert cfg["task"]["name"] == "deep-sea-treasure" and cfg["task"]["map"] == "concave"
        assert "optimum" in text and "fraction" in text
    else:
        assert cfg["task"]["name"] == env_id and "derived" in cfg["task"]
        assert "support (derived; stored in the checkpoint)" in text and "no exact model: Monte-Carlo" in text
        assert len(cfg["metadata"]["visited"]) > 10          # what the dashboard lists
    # the CLI's evaluate on the checkpoint
    code, text, err = run_cli(capsys, "evaluate", str(out), "--episodes", "4")
    assert code == 0, err
    assert ("Monte-Carlo" in text) != modelled
    # and inspect at a visited state (the modelled one: its start)
    state = "0,0" if modelled else ",".join(f"{x:g}" for x in cfg["metadata"]["visited"][1]["obs"])
    code, text, err = run_cli(capsys, "inspect", str(out), f"--state={state}")     # "=": a value may start with "-"
    assert code == 0, err
    assert "<- ESR-greedy" in text and text.count("E[u]=") == mocdqn.make_task(**cfg["task"]).n_actions
    # the Python API: load and evaluate; the loaded task is the trained one, encoding and support included
    agent = mocdqn.load(out)
    assert agent.task.to_json() == cfg["task"] and agent.task.n_objectives == d
    ev = evaluate(agent, episodes=4, seed=3)
    assert math.isfinite(ev.greedy.esr) and len(ev.greedy.mean_return) == d
    if modelled:
        assert ev.optimum is not None and ev.fraction_greedy is not None
    else:
        assert ev.optimum is None and ev.fraction_greedy is None
        episodes = 1 if agent.task.deterministic else 4
        assert ev.greedy.episodes == episodes and (ev.greedy.ci95 >= 0 or math.isnan(ev.greedy.ci95))
    # the dashboard answers /distribution at a listed state
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.settings import Settings
    ck = tmp_path / "checkpoints"
    ck.mkdir()
    app = create_app(Settings(agents_dir=tmp_path / "agents", checkpoints_dir=ck, warm_up=False, viser_port=0))
    with TestClient(app) as client:
        listing = client.get("/api/agents/run/states").json()
        rows = listing["states"]
        assert listing["exact_model"] == modelled and (listing["layout"]["kind"] == "embedding") != modelled
        row = rows[min(3, len(rows) - 1)]
        r = client.post("/api/agents/run/distribution", json={"state": row["state"], "accrued": row["accrued"], "t": row["t"]})
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["greedy_action"] in range(agent.task.n_actions) and len(body["actions"]) == agent.task.n_actions
        probs = np.asarray([a["joint"] for a in body["actions"]])
        assert np.allclose(probs.reshape(len(probs), -1).sum(1), 1.0, atol=1e-6)
        assert body["optimum"].get("no_exact_model", False) != modelled


def test_the_python_api_trains_on_an_env_object_with_its_keyword_arguments():
    env = mo_gymnasium.make("fruit-tree-v0", depth=5)      # not the modelled depth 7: trained without a model
    task = mocdqn.make_task(env)
    assert isinstance(task, GymTask) and task.env_kwargs == {"depth": 5} and task.n_objectives == 6
    agent = mocdqn.train(env, "product", steps=300, seed=0, objectives=[0, 1],
                         config=default_config(task.name, hidden=(16,), learning_starts=50, eval_every=300,
                                               eval_episodes=2, n_envs=2, targets_process="off"))
    assert agent.task.objectives == (0, 1) and agent.task.env_kwargs == {"depth": 5}
    # the modelled depth keeps its exact model
    assert not isinstance(mocdqn.make_task(mo_gymnasium.make("fruit-tree-v0", depth=7)), GymTask)


def test_a_task_without_a_model_says_so_where_a_model_is_needed():
    task = mocdqn.make_task("four-room-v0")
    for call in (lambda: task.transitions(task.initial_state(), 0), task.states, task.graph):
        with pytest.raises(NoExactModel, match=r"four-room-v0 has no exact model in mocdqn"):
            call()
    with pytest.raises(NoExactModel):
        mocdqn.exact_optimum(task, mocdqn.utility("product", n_objectives=3))


def test_bad_environment_arguments_are_refused_naming_them():
    with pytest.raises(TaskError, match=r"^env-kwargs: mo-mountaincar-v0 does not take them"):
        mocdqn.make_task("mo-mountaincar-v0", env_kwargs={"no_such_argument": 1})
    with pytest.raises(TaskError, match=r"^env: mo-mountaincarcontinuous-v0 has actions Box"):
        mocdqn.make_task("mo-mountaincarcontinuous-v0")
    with pytest.raises(TaskError, match=r"^objectives: index 3 out of range for fishwood-v0"):
        mocdqn.make_task("fishwood-v0", objectives=[0, 3])
    with pytest.raises(TaskError, match=r"^map: only the modelled environments have maps"):
        mocdqn.make_task("four-room-v0", map="concave")


def test_stochasticity_is_probed_or_declared_never_read_from_the_name():
    assert mocdqn.make_task("resource-gathering-v0").stochastic          # enemies attack at random
    assert not mocdqn.make_task("four-room-v0").stochastic
    assert "start state" in mocdqn.make_task("mo-mountaincar-v0").why_stochastic
    declared = mocdqn.make_task("four-room-v0", stochastic=True)
    assert declared.stochastic and not declared.deterministic and declared.why_stochastic == "declared"
    # the toy, probed as an unknown environment, is found stochastic (its a1 branches)
    assert make_gym_task("mocdqn/toy-momdp-v0", horizon=2).stochastic
    with pytest.raises(TaskError, match=r"^stochastic: toy has an exact model"):
        mocdqn.make_task("toy", stochastic=True)


def test_observation_encodings_of_every_space_kind():
    space = spaces.Dict({"pos": spaces.Box(0, 4, (2,), dtype=np.int32), "speed": spaces.Box(-1.0, 1.0, (1,)),
                         "free": spaces.Box(-np.inf, np.inf, (1,)), "door": spaces.Discrete(3),
                         "bits": spaces.MultiBinary(2), "dial": spaces.MultiDiscrete([2, 4])})
    flat = spaces.flatten_space(space)
    rng = np.random.default_rng(0)
    samples = np.stack([spaces.flatten(space, space.sample()) for _ in range(200)]).astype(np.float64)
    offsets = np.cumsum([0] + [spaces.flatdim(s) for s in space.spaces.values()])
    free = offsets[list(space.spaces).index("free")]
    samples[:, free] = rng.normal(5.0, 2.0, 200)          # a finite sample of the unbounded entry
    enc = make_encoding(space, samples)
    assert enc.n_obs == flat.shape[0]
    x = enc(samples)
    assert x.shape == (200, enc.n_features) and np.isfinite(x).all()
    onehots = x[:, :sum(enc.count)]
    assert np.allclose(onehots.sum(1), len(enc.count))        # one 1 per one-hot entry
    assert enc.how[free] == "probe" and abs(enc.center[enc.scaled.index(free)] - 5.0) < 0.5
    assert enc.how.count("one-hot") == 2                       # the integer Box "pos"; not the flattened one-hots
    assert "bounds" in enc.how
    scaled = x[:, sum(enc.count):]
    assert np.abs(scaled[:, [k for k, i in enumerate(enc.scaled) if enc.how[i] == "bounds"]]).max() <= 1.0 + 1e-6
    # a one-hot of the grid world's cells, not a scaled coordinate: resource-gathering's 4 integer entries
    task = mocdqn.make_task("resource-gathering-v0")
    assert task.encoding.how == ("one-hot",) * 4 and task.n_features == 24


def _return_envelope(task):
    """Per objective, the smallest and largest discounted future return any policy can get from any (state, t)
    of the exact model: [min, max] over the reachable (state, t)."""
    lo, hi = np.full(task.n_objectives, np.inf), np.full(task.n_objectives, -np.inf)
    gamma = np.asarray(task.gamma)
    memo: dict = {}

    def bounds(s, t):
        if t >= task.horizon:
            return np.zeros(task.n_objectives), np.zeros(task.n_objectives)
        key = (s, t)
        if key not in memo:
            mins, maxs = [], []
            for a in range(task.n_actions):
                try:
                    outcomes = task.transitions(s, a)
                except ValueError:
                    return np.zeros(task.n_objectives), np.zeros(task.n_objectives)
                for _, s2, r, term in outcomes:
                    f_lo, f_hi = (np.zeros(task.n_objectives),) * 2 if term else bounds(s2, t + 1)
                    mins.append(r + gamma * f_lo)
                    maxs.append(r + gamma * f_hi)
            memo[key] = (np.min(mins, 0), np.max(maxs, 0))
        return memo[key]

    import sys
    sys.setrecursionlimit(10_000)
    start = task.initial_state()
    frontier = {(start, 0)}
    seen = set()
    while frontier:
        s, t = frontier.pop()
        if (s, t) in seen or t >= task.horizon:
            continue
        seen.add((s, t))
        b_lo, b_hi = bounds(s, t)
        lo, hi = np.minimum(lo, b_lo), np.maximum(hi, b_hi)
        for a in range(task.n_actions):
            try:
                for _, s2, _, term in task.transitions(s, a):
                    if not term:
                        frontier.add((s2, t + 1))
            except ValueError:
                break
    return lo, hi


@pytest.mark.parametrize(("env_id", "kwargs", "name", "horizon"), [
    ("mocdqn/toy-momdp-v0", {}, "toy", 2),
    ("fruit-tree-v0", {"depth": 7}, "fruit-tree", 7),
    ("deep-sea-treasure-v0", {}, "deep-sea-treasure", 30),
    ("deep-sea-treasure-concave-v0", {}, "deep-sea-treasure", 30),
])
def test_derived_supports_hold_every_return_of_the_papers_tasks(env_id, kwargs, name, horizon):
    """The paper's tasks probed as if unknown (their reward space, horizon, gamma and random episodes only):
    the derived support contains every future return the exact model allows from any reachable (state, t)."""
    modelled = mocdqn.make_task(env_id, horizon=horizon)
    derived = make_gym_task(env_id, env_kwargs=kwargs, gamma=list(modelled.gamma), horizon=horizon,
                            objectives=list(modelled.objectives)).default_support()
    lo, hi = _return_envelope(modelled)
    assert np.all(np.asarray(derived["v_min"]) <= lo + 1e-6), (derived, lo)
    assert np.all(np.asarray(derived["v_max"]) >= hi - 1e-6), (derived, hi)


def test_derive_support_rules():
    # bounded tightly enough: the reward space's bound, which no return can leave
    s = derive_support(np.array([-1.0]), np.array([0.0]), [1.0], 10, probe_returns=np.array([[-10.0], [-4.0]]))
    assert s["v_min"] == [-10.0] and s["v_max"] == [0.0] and "reward space allows" in s["how"][0]
    # a bound far looser than anything seen (paid once, bounded as if every step): the probe, widened
    s = derive_support(np.array([0.0]), np.array([10.0]), [1.0], 100, probe_returns=np.array([[0.0], [8.0]]))
    assert s["v_min"] == [0.0] and 10.0 <= s["v_max"][0] <= 13.0 and "probe" in s["how"][0]
    # an unbounded reward space is handled, not crashed on
    s = derive_support(np.array([-np.inf]), np.array([0.0]), [0.99], 100, probe_returns=np.array([[-50.0], [-3.0]]))
    assert math.isfinite(s["v_min"][0]) and s["v_min"][0] < -50.0 and s["v_max"] == [0.0]


def _clipped(task, support, steps):
    config = default_config(task.name, hidden=(32, 32), learning_starts=100, eval_every=10 * steps, n_envs=4,
                            targets_process="off")
    return train_run(task, ["product"], steps=steps, seed=0, config=config, support=support).clipped


@pytest.mark.parametrize(("name", "steps"), [("toy", 3000), ("fruit-tree", 2000)])
def test_no_target_mass_falls_off_the_papers_supports(name, steps):
    """In the run's last 1000 steps (a softmax puts some mass on every atom, so "none" is below the 0.1 %
    that the warning names; the first targets of an untrained network spread over the whole grid)."""
    task = mocdqn.make_task(name)
    result = _clipped(task, None, steps)
    assert result.max() < 1e-3, result
    assert TrainResult(None, [], False, 0.0, clipped=result).clipped_warning(task.objective_names) is None


def test_a_too_small_support_is_counted_and_named():
    task = mocdqn.make_task("toy")      # its returns reach 11 on each objective
    small = Support(v_min=[0.0, 0.0], v_max=[8.0, 8.0], n_atoms=[9, 9], n_objectives=2)
    clipped = _clipped(task, small, 3000)
    assert clipped[:, 1].max() > 0.01 and np.all(clipped[:, 0] == 0.0)    # above v_max only
    warning = TrainResult(None, [], False, 0.0, clipped=clipped).clipped_warning(task.objective_names)
    assert warning.startswith("support: the Bellman targets fell off the grid") and "above v_max" in warning


def test_the_derived_choice_is_stored_and_a_loaded_task_is_not_probed_again(tmp_path, monkeypatch):
    task = mocdqn.make_task("four-room-v0", horizon=50)
    recipe = task.to_json()
    import mocdqn.envs.generic as generic

    def no_probe(*args, **kwargs):
        raise AssertionError("probed again")
    monkeypatch.setattr(generic, "probe", no_probe)
    again = mocdqn.make_task(**json.loads(json.dumps(recipe)))
    assert again == task and again.default_support() == task.default_support()
    assert Path(generic.__file__).name == "generic.py"


def test_the_dashboard_offers_and_trains_an_environment_without_a_model(tmp_path):
    """GET /api/environments lists the MO-Gymnasium environments beside the modelled ones, and POST /api/runs
    trains one (the training form's request): the finished agent is listed, its states are the visited ones."""
    import time

    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.settings import Settings
    (tmp_path / "agents").mkdir()
    app = create_app(Settings(agents_dir=tmp_path / "agents", checkpoints_dir=tmp_path / "ck", warm_up=False, viser_port=0))
    with TestClient(app) as client:
        envs = {e["name"]: e for e in client.get("/api/environments").json()}
        assert envs["toy"]["exact_model"] and not envs["four-room-v0"]["exact_model"]
        assert envs["resource-gathering-v0"]["objective_names"] == ["enemy", "gold", "gem"]
        r = client.post("/api/runs", json={"env": "four-room-v0", "utility": "weighted", "steps": 600, "seed": 0})
        assert r.status_code == 202, r.text
        run_id = r.json()["id"]
        deadline = time.monotonic() + 240
        while (info := client.get(f"/api/runs/{run_id}").json())["status"] not in ("finished", "failed"):
            assert time.monotonic() < deadline, info
            time.sleep(0.3)
        assert info["status"] == "finished", info
        listing = client.get(f"/api/agents/{info['agent_id']}/states").json()
        assert listing["exact_model"] is False and len(listing["states"]) > 10
        curve = info.get("evaluations") or []
        assert all(row["optimum"] is None for e in curve for row in e["learners"])
