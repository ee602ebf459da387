"""The paper's environments by their Gymnasium ids and as env objects: `make_task` maps each to the task
(and map) it is, and refuses, naming why, what this version has no exact model of."""
from __future__ import annotations

import warnings

import mo_gymnasium
import pytest

import mocdqn
from mocdqn.envs import GymTask, TaskError, gym_ids, make_task
from mocdqn.utilities import utility

ID_TASKS = {
    "deep-sea-treasure-v0": ("deep-sea-treasure", "default"),
    "deep-sea-treasure-concave-v0": ("deep-sea-treasure", "concave"),
    "deep-sea-treasure-mirrored-v0": ("deep-sea-treasure", "mirrored"),
    "mocdqn/deep-sea-treasure-mocac-v0": ("deep-sea-treasure", "mocac"),
    "fruit-tree-v0": ("fruit-tree", None),
    "mocdqn/toy-momdp-v0": ("toy", None),
}


def made(env_id: str, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return mo_gymnasium.make(env_id, **kwargs)


def test_every_gym_id_of_the_registered_environments_is_listed():
    assert gym_ids() == ID_TASKS


@pytest.mark.parametrize("env_id", sorted(ID_TASKS))
def test_a_gym_id_is_the_task_of_its_name_and_map(env_id):
    name, map_ = ID_TASKS[env_id]
    task = make_task(env_id)
    assert task == make_task(name, map=map_)
    # the other parameters as for the name
    assert make_task(env_id, horizon=5, gamma=0.9) == make_task(name, map=map_, horizon=5, gamma=0.9)
    # the same map given twice is fine; another one is refused, naming both
    assert make_task(env_id, map=map_) == task if map_ else True
    if map_ is not None:
        other = "concave" if map_ != "concave" else "default"
        with pytest.raises(TaskError, match=rf"^map: {env_id} is the deep-sea-treasure map '{map_}'; got map='{other}'"):
            make_task(env_id, map=other)


@pytest.mark.parametrize(("env_id", "kwargs"), [("deep-sea-treasure-v0", {}), ("deep-sea-treasure-concave-v0", {}),
                                                ("fruit-tree-v0", {"depth": 7})])
def test_an_env_object_made_from_a_known_id_is_its_task(env_id, kwargs):
    name, map_ = ID_TASKS[env_id]
    assert make_task(made(env_id, **kwargs)) == make_task(name, map=map_)


def test_an_env_object_the_exact_model_does_not_describe_is_trained_without_it():
    # MO-Gymnasium's Fruit-Tree defaults to depth 6; mocdqn's exact model is the paper's depth 7: another
    # depth is any other Gymnasium environment (no exact model), with the keyword arguments it was made with
    for env, kwargs in ((made("fruit-tree-v0"), {}), (made("fruit-tree-v0", depth=5), {"depth": 5}),
                        (made("resource-gathering-v0"), {})):
        task = make_task(env)
        assert isinstance(task, GymTask) and not task.has_exact_model and task.env_kwargs == kwargs
    assert make_task("fruit-tree-v0", env_kwargs={"depth": 5}) == make_task(made("fruit-tree-v0", depth=5))
    with pytest.raises(TaskError, match=r"^env_kwargs: the env object was made with \{'depth': 5\}"):
        make_task(made("fruit-tree-v0", depth=5), env_kwargs={"depth": 6})


def test_a_registered_id_without_an_exact_model_is_a_task_without_one():
    task = make_task("four-room-v0")
    assert isinstance(task, GymTask) and task.name == "four-room-v0" and not task.has_exact_model
    with pytest.raises(TaskError, match=r"^env: unknown environment 'no-such-env-v0'; allowed: .* \(or their Gymnasium ids"):
        make_task("no-such-env-v0")


def test_train_takes_an_env_object():
    """The issue's report: `mocdqn.train(env, ...)` on an env object failed with an AttributeError."""
    agent = mocdqn.train(made("deep-sea-treasure-concave-v0"), "dst-debt:debt=20,deadline=19", steps=150)
    assert agent.task == make_task("deep-sea-treasure", map="concave")
    obs = agent.task.observation(agent.task.initial_state())
    assert agent.act(obs, accrued=[0.0, 0.0], t=0, utility=utility("dst-debt:debt=20,deadline=19")) in range(4)
