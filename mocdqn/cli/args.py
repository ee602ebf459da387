"""What several commands parse alike: environments, hyper-parameters, supports, numbers, states."""
from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np

from ..core import Support
from ..core.support import SupportError
from ..envs import environment, environment_names, gym_ids, make_task
from ..learn.config import Config, default_config
from ..learn.hyperparameters import allowed, python_type
from ..learn.particles import support_box


class CLIError(ValueError):
    """A bad command-line argument; the message starts with its name."""


def floats(name: str, text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(x) for x in str(text).replace(" ", "").split(",") if x != ""]
    except ValueError:
        raise CLIError(f"{name}: expected comma-separated numbers, got {text!r}") from None


def ints(name: str, text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        return [int(x) for x in str(text).replace(" ", "").split(",") if x != ""]
    except ValueError:
        raise CLIError(f"{name}: expected comma-separated whole numbers, got {text!r}") from None


def add_task_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("env", help=f"environment: {', '.join(environment_names())} (alias dst), or its Gymnasium id: "
                              f"{', '.join(gym_ids())} (these have exact models); or any other registered "
                              f"MO-Gymnasium id with discrete actions, e.g. resource-gathering-v0, four-room-v0, "
                              f"mo-mountaincar-v0 (Monte-Carlo evaluation, encoding and support derived)")
    p.add_argument("--env-kwargs", metavar="JSON", default=None,
                   help="keyword arguments of mo_gymnasium.make, a JSON object, e.g. '{\"depth\": 6}'")
    p.add_argument("--stochastic", default=None, action=argparse.BooleanOptionalAction,
                   help="declare a Gymnasium environment (stochastic or deterministic) instead of letting its probe "
                        "decide (evaluation runs one greedy episode of a deterministic one)")
    p.add_argument("--objectives", help="objective indices to keep, e.g. 0,1,2 (fruit-tree; default 0,1,2)")
    p.add_argument("--map", help="deep-sea-treasure map: default, concave, mirrored, mocac")
    p.add_argument("--gamma", help="discount, one value or one per objective (default per environment)")
    p.add_argument("--horizon", type=int, help="episode time limit in steps (default per environment)")


def task_from_args(args):
    gamma = floats("gamma", args.gamma)
    if gamma is not None and len(gamma) == 1:
        gamma = gamma[0]
    env_kwargs = None
    text = getattr(args, "env_kwargs", None)
    if text is not None:
        try:
            env_kwargs = json.loads(text)
        except json.JSONDecodeError as e:
            raise CLIError(f"env-kwargs: not JSON ({e.msg} at character {e.pos}): {text!r}") from None
        if not isinstance(env_kwargs, dict):
            raise CLIError(f"env-kwargs: must be a JSON object of keyword arguments, got {text!r}")
    return make_task(args.env, objectives=ints("objectives", args.objectives), map=args.map, gamma=gamma,
                     horizon=args.horizon, env_kwargs=env_kwargs, stochastic=getattr(args, "stochastic", None))


def _shown(value: Any) -> str:
    if isinstance(value, tuple | list):
        return ",".join(str(v) for v in value)
    if value is None:
        return "none"
    return str(value)


def default_text(name: str) -> str:
    """The default of hyper-parameter ``name`` and, where an environment's tuned defaults differ, theirs
    (``%`` escaped for argparse)."""
    base = Config.__pydantic_fields__[name].default
    own = {env: environment(env).config[name] for env in environment_names()
           if name in environment(env).config and environment(env).config[name] != base}
    text = f"Default: {_shown(base)}"
    if own:
        text += " (" + ", ".join(f"{env} {_shown(v)}" for env, v in sorted(own.items())) + ")"
    return (text + ".").replace("%", "%%")


def add_config_args(p: argparse.ArgumentParser) -> None:
    """One flag per `Config` field, from its type and docstring; unset flags stay None (the
    environment's tuned defaults apply)."""
    g = p.add_argument_group("hyper-parameters (defaults per environment: mocdqn/envs/<name>/defaults.py)")
    for name, info in Config.__pydantic_fields__.items():
        flag, dest = "--" + name.replace("_", "-"), f"hp_{name}"
        kind, choices = python_type(info.annotation)
        help_text = f"{info.description} Allowed: {allowed(info.annotation, info.metadata)}. {default_text(name)}"
        if kind is bool:
            g.add_argument(flag, dest=dest, action=argparse.BooleanOptionalAction, default=None, help=help_text)
        elif kind is tuple:
            g.add_argument(flag, dest=dest, default=None, metavar="N,N", help=help_text + " Comma-separated, e.g. 256,256.")
        elif choices is not None:   # checked by Config, so that the error is one line like the others
            g.add_argument(flag, dest=dest, default=None, metavar="|".join(choices), help=help_text)
        else:
            g.add_argument(flag, dest=dest, type=kind, default=None, metavar=kind.__name__.upper(), help=help_text)


def config_from_args(args, task):
    overrides: dict[str, Any] = {}
    for key, value in vars(args).items():
        if key.startswith("hp_") and value is not None:
            name = key[3:]
            if name == "hidden":
                value = tuple(ints("hidden", value) or ())
            overrides[name] = value
    return default_config(task.name, **overrides)


def support_from_args(args, task, config=None):
    base = task.default_support()
    if config is not None and config.representation == "particles":
        base = support_box(base)      # a box for the points: no grid of atoms is allocated
    d = task.n_objectives
    v_min = floats("v-min", args.v_min) or base["v_min"]
    v_max = floats("v-max", args.v_max) or base["v_max"]
    n_atoms = ints("n-atoms", args.n_atoms) or base["n_atoms"]
    values = atom_values(getattr(args, "atoms", None) or [], task.objective_names)
    if values is not None:
        # an axis given by its atoms takes its bounds and count from them
        v_min, v_max, n_atoms = ([None if values[j] else x for j, x in enumerate(_per_objective(v, d))]
                                 for v in (v_min, v_max, n_atoms))
    try:
        return Support(v_min=v_min, v_max=v_max, n_atoms=n_atoms, n_objectives=d, values=values)
    except SupportError as e:
        raise CLIError(str(e)) from None


def _per_objective(v, d: int) -> list:
    return list(v) * d if len(v) == 1 else list(v)


def atom_values(items: list[str], objective_names) -> list[list[float] | None] | None:
    """``--atoms NAME=v,v,...`` (repeatable; NAME an objective's name or index) -> ``Support(values=...)``."""
    if not items:
        return None
    names = list(objective_names)
    out: list[list[float] | None] = [None] * len(names)
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not text.strip():
            raise CLIError(f"atoms: expected OBJECTIVE=v,v,... (objective by name or index: {', '.join(names)}), got {item!r}")
        j = int(key) if key.isdigit() else (names.index(key) if key in names else None)
        if j is None or not 0 <= j < len(names):
            raise CLIError(f"atoms: unknown objective {key!r}; allowed: {', '.join(names)} or 0..{len(names) - 1}")
        if out[j] is not None:
            raise CLIError(f"atoms: objective {names[j]!r} given twice")
        out[j] = floats("atoms", text)
    return out


def print_json(obj) -> None:
    print(json.dumps(obj, indent=2, default=json_default))


def json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o).__name__)


def fmt(vec) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in vec) + ")"


def parse_state(task, text: str):
    values = floats("state", text)
    obs = task.observation(task.initial_state())
    shape = np.asarray(obs).shape
    size = int(np.prod(shape)) if shape else 1
    if len(values) != size:
        raise CLIError(f"state: {task.name} observations have {size} value(s), got {len(values)}")
    arr = np.asarray(values, dtype=np.asarray(obs).dtype).reshape(shape)
    if not task.has_exact_model:        # any flattened observation of the right length
        if not np.all(np.isfinite(arr)):
            raise CLIError(f"state: {task.name} observations are finite numbers, got {text!r}")
        return arr
    known = [np.asarray(task.observation(s)) for s in task.states()]
    if not any(np.array_equal(arr, k) for k in known):
        raise CLIError(f"state: {text!r} is not a reachable state of {task.name}")
    return arr
