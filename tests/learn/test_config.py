"""MO-CDQN's hyper-parameters: validated from their types, documented by their docstrings, tuned per
environment by the environment's folder."""
from __future__ import annotations

import math

import pytest

import mocdqn
from mocdqn.envs import environment, environment_names
from mocdqn.learn.config import Config, default_config, field_docs
from mocdqn.learn.hyperparameters import ConfigError


@pytest.mark.parametrize(("changes", "message"), [
    (dict(learning_rate=0.0), "learning_rate: must be in (0.0, 1.0], got 0.0"),
    (dict(learning_rate=math.inf), "learning_rate: must be in (0.0, 1.0], got inf"),
    (dict(learning_rate_end=2.0), "learning_rate_end: must be in [0.0, 1.0] or None, got 2.0"),
    (dict(batch_size=0), "batch_size: must be a whole number >= 1, got 0"),
    (dict(batch_size=True), "batch_size: must be a whole number >= 1, got True"),
    (dict(batch_size=64.0), "batch_size: must be a whole number >= 1, got 64.0"),
    (dict(learning_starts=-1), "learning_starts: must be a whole number >= 0, got -1"),
    (dict(n_step=33), "n_step: must be a whole number in [1, 32], got 33"),
    (dict(time_features="cubic"), "time_features: must be 'linear' or 'onehot' or 'thermometer', got 'cubic'"),
    (dict(bootstrap_from="best"), "bootstrap_from: must be 'own' or 'all', got 'best'"),
    (dict(hidden=()), "hidden: must be a non-empty tuple, got ()"),
    (dict(hidden=(64, 0)), "hidden[1]: must be a whole number in [1, 4096], got 0"),
    (dict(hidden=(64, 5000)), "hidden[1]: must be a whole number in [1, 4096], got 5000"),
    (dict(double_dqn=1), "double_dqn: must be true or false, got 1"),
    (dict(exploration_duration=0.5), "exploration_duration: must be in [1.0, 100.0], got 0.5"),
    (dict(tau=1.5), "tau: must be in (0.0, 1.0], got 1.5"),
])
def test_a_refused_value_names_the_field_what_is_allowed_and_what_was_given(changes, message):
    with pytest.raises(ConfigError) as e:
        Config(**changes)
    assert str(e.value) == message
    assert isinstance(e.value, mocdqn.ConfigError) and isinstance(e.value, ValueError)


def test_unknown_fields_are_refused_listing_the_allowed_ones():
    with pytest.raises(ConfigError, match="unknown hyper-parameter 'lr'; allowed: hidden, time_features"):
        Config(lr=0.1)
    with pytest.raises(ConfigError, match=r"unknown hyper-parameter\(s\) \['lr'\]"):
        Config.from_json({"lr": 0.1})


def test_frozen_json_round_trip_and_replace_validates():
    c = Config(hidden=[32, 16], learning_rate_end=1e-5)       # a list of widths is taken as the tuple
    assert c.hidden == (32, 16)
    assert Config.from_json(c.to_json()) == c and c.to_json()["hidden"] == [32, 16]
    with pytest.raises(AttributeError):
        c.tau = 0.5                                           # frozen
    assert c.replace(tau=0.5).tau == 0.5
    with pytest.raises(ConfigError, match="tau"):
        c.replace(tau=2.0)


def test_every_field_has_a_docstring_for_the_command_line():
    docs = field_docs()
    assert set(docs) == {name for name in Config.__pydantic_fields__}
    assert all(len(text) > 10 for text in docs.values()), [k for k, v in docs.items() if len(v) <= 10]


def test_each_environment_folder_tunes_its_defaults_and_overrides_win():
    for name in environment_names():
        tuned = environment(name).config
        c = default_config(name)
        assert all(getattr(c, k) == (tuple(v) if isinstance(v, list) else v) for k, v in tuned.items()), name
    assert default_config("toy", tau=0.5, batch_size=None).tau == 0.5           # None: not given
    assert default_config("toy").batch_size == environment("toy").config["batch_size"]
    assert default_config("not-an-environment") == Config()
    with pytest.raises(ConfigError, match="unknown hyper-parameter"):
        default_config("toy", lr=0.1)
