"""One folder per environment: what it declares is known nowhere else, and adding an environment is
adding a folder (shown with a new one, written here and used through the command line and the API)."""
from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium

from mocdqn.envs import REGISTERED_IDS, environment, environment_names
from mocdqn.envs.deep_sea_treasure import MAPS

REPO = Path(__file__).resolve().parents[2]
ENVS = REPO / "mocdqn" / "envs"
#: The paper's experiments name the paper's environments by design (and the toy demo is the paper's).
PAPER = {REPO / "mocdqn" / "experiments" / "protocols.py", REPO / "mocdqn" / "cli" / "demo.py"}


def _folder_of(name: str) -> Path:
    return Path(sys.modules[type(environment(name).model).__module__].__file__).parent


def _literals(path: Path) -> set[str]:
    """The string constants of a Python file, docstrings left out."""
    tree = ast.parse(path.read_text())
    docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                  if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
                  and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    return {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
            and id(n) not in docstrings}


def test_each_environment_lives_in_its_own_folder_with_model_layout_and_defaults():
    folders = {name: _folder_of(name) for name in environment_names()}
    assert {f.name for f in folders.values()} == {"toy", "fruit_tree", "deep_sea_treasure"}
    for folder in folders.values():
        assert {"__init__.py", "model.py", "layout.py", "defaults.py"} <= {p.name for p in folder.iterdir()}
    # the MOCAC map is a folder of its own, adding a map (and a Gymnasium id) to Deep-Sea-Treasure
    assert (ENVS / "deep_sea_treasure_mocac" / "env.py").is_file()
    assert MAPS["mocac"].env_id in REGISTERED_IDS and "mocac" in environment("deep-sea-treasure").maps
    assert "mocdqn/toy-momdp-v0" in REGISTERED_IDS


def test_no_other_module_names_an_environment():
    names = {}
    for env in environment_names():
        folder = _folder_of(env)
        names[folder] = {env, *environment(env).aliases}
    names[ENVS / "deep_sea_treasure_mocac"] = set()
    for folder in list(names):
        names[folder] |= {i for i in gymnasium.registry if any(
            (p.parent == folder or p.parent.parent == folder) for p in _spec_paths(i))}
    code = [p for p in (REPO / "mocdqn").rglob("*.py")] + [p for p in (REPO / "app").rglob("*.py")]
    for path in code:
        if path in PAPER:
            continue
        found = _literals(path)
        for folder, own in names.items():
            if folder in path.parents:
                continue
            assert not (own & found), f"{path.relative_to(REPO)} names {sorted(own & found)} of {folder.name}/"
    page = "\n".join(p.read_text() for p in (REPO / "static").rglob("*") if p.suffix in (".js", ".html"))
    for own in names.values():
        for name in own:
            assert not re.search(rf"[\"'`]{re.escape(name)}[\"'`]", page), f"static/ names {name!r}"


def _spec_paths(env_id: str) -> list[Path]:
    entry = gymnasium.registry[env_id].entry_point
    if not isinstance(entry, str) or not entry.startswith("mocdqn."):
        return []
    module = entry.split(":")[0]
    return [REPO / Path(*module.split(".")).with_suffix(".py")]


CHAIN = {
    "__init__.py": '''
        """A three-cell chain: step right to collect (1, 0) per cell, or stop at once for (0, 2)."""
        from mocdqn.envs import Environment, register

        from . import defaults, layout
        from .model import ChainModel

        ENVIRONMENT = register(Environment(
            name="chain", aliases=("three-cells",), model=ChainModel(), deterministic=True, has_action_mask=False,
            config=defaults.CONFIG, default_utility=defaults.UTILITY, label=layout.label, layout=layout.layout,
            state_form=layout.state_form))
    ''',
    "env.py": '''
        import gymnasium as gym
        import numpy as np
        from gymnasium import spaces


        class Chain(gym.Env):
            metadata = {"render_modes": []}

            def __init__(self, render_mode=None):
                self.render_mode = render_mode
                self.observation_space = spaces.Discrete(4)
                self.action_space = spaces.Discrete(2)
                self.reward_space = spaces.Box(0.0, 2.0, shape=(2,), dtype=np.float32)
                self.reward_dim = 2
                self.cell = 0

            def reset(self, seed=None, options=None):
                super().reset(seed=seed)
                self.cell = 0
                return np.int64(0), {}

            def step(self, action):
                if action == 1:        # stop: (0, 2)
                    return np.int64(3), np.array([0.0, 2.0], dtype=np.float32), True, False, {}
                self.cell += 1
                return np.int64(self.cell), np.array([1.0, 0.0], dtype=np.float32), self.cell == 3, False, {}
    ''',
    "model.py": '''
        import gymnasium
        import numpy as np

        if "chain-v0" not in gymnasium.registry:
            gymnasium.register(id="chain-v0", entry_point="chain_env.env:Chain", max_episode_steps=3)


        class ChainModel:
            env_kwargs = {}
            reward_dim = 2
            objective_names = ("distance", "rest")
            action_names = ("right", "stop")
            default_objectives = (0, 1)
            default_gamma = 1.0
            default_horizon = 3
            any_objectives = False

            def env_id(self, map):
                return "chain-v0"

            def n_features(self, map):
                return 4

            def node_index(self, obs, map):
                return np.asarray(obs).reshape(len(obs), -1)[:, 0].astype(np.int64)

            def legal(self, obs, map):
                return None

            def state_of(self, obs):
                return (int(np.asarray(obs).reshape(-1)[0]),)

            def observation(self, state):
                return np.int64(state[0])

            def transitions(self, env, state, action):
                cell = state[0]
                if action == 1:
                    return [(1.0, (3,), np.array([0.0, 2.0], dtype=np.float32), True)]
                return [(1.0, (cell + 1,), np.array([1.0, 0.0], dtype=np.float32), cell + 1 == 3)]

            def support(self, map, objectives):
                return {"v_min": [0.0, 0.0], "v_max": [3.0, 2.0], "n_atoms": [4, 3]}
    ''',
    "layout.py": '''
        def label(task, state):
            return f"cell {state[0]}"


        def state_form(task):
            return "[cell] with cell in 0..3"


        def layout(task, graph):
            return {"kind": "graph", "edges": [],
                    "nodes": [{"id": str(s[0]), "x": s[0], "y": 0, "label": f"cell {s[0]}"} for s in graph.states]}
    ''',
    "defaults.py": '''
        UTILITY = "min"
        CONFIG = dict(hidden=(16,), learning_starts=20, batch_size=16, eval_every=100, eval_episodes=1)
    ''',
}


def test_a_new_environment_is_one_folder(tmp_path):
    """Written to a folder (plus the two lines of package metadata that name it to mocdqn), a new
    environment trains, is solved exactly and is offered by the dashboard, with no other change."""
    site = tmp_path / "site"
    for name, text in CHAIN.items():
        (site / "chain_env" / name).parent.mkdir(parents=True, exist_ok=True)
        (site / "chain_env" / name).write_text(textwrap.dedent(text).lstrip())
    meta = site / "chain_env-0.1.dist-info"
    meta.mkdir()
    (meta / "METADATA").write_text("Metadata-Version: 2.1\nName: chain-env\nVersion: 0.1\n")
    (meta / "entry_points.txt").write_text("[mocdqn.environments]\nchain = chain_env\n")
    env = {"PYTHONPATH": str(site), "OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"}
    mocdqn = [str(Path(sys.executable).with_name("mocdqn"))]
    # the exact optimum of r0 + 2 r1: walk two cells, then stop: (2, 2), worth 6 (walking on ends at (3, 0))
    out = subprocess.run([*mocdqn, "optimum", "three-cells", "--utility", "expr:r0 + 2*r1", "--json"], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["value"] == 6.0
    run = subprocess.run([*mocdqn, "train", "chain", "--utility", "expr:r0 + 2*r1", "--steps", "300", "--no-progress",
                          "--out", str(tmp_path / "run")], env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "optimum 6.0000" in run.stdout and (tmp_path / "run" / "config.json").is_file()
    probe = textwrap.dedent('''
        import json
        from fastapi.testclient import TestClient
        from app.main import create_app
        from app.settings import Settings
        with TestClient(create_app(Settings(checkpoints_dir={ckpt!r}, agents_dir={agents!r}))) as c:
            envs = c.get("/api/environments").json()
            states = c.post("/api/agents/load", json={{"path": "run"}}).json()
            listing = c.get("/api/agents/" + states["id"] + "/states").json()
            print(json.dumps({{"envs": envs, "listing": listing}}))
    ''').format(ckpt=str(tmp_path), agents=str(tmp_path / "none"))
    api = subprocess.run([sys.executable, "-c", probe], env={**env, "PYTHONPATH": f"{site}:{REPO}"}, cwd=REPO,
                         capture_output=True, text=True, timeout=300)
    assert api.returncode == 0, api.stderr
    got = json.loads(api.stdout.strip().splitlines()[-1])
    chain = next(e for e in got["envs"] if e["name"] == "chain")
    assert chain["default_utility"] == "min" and chain["aliases"] == ["three-cells"] and chain["maps"] == []
    assert [r["label"] for r in got["listing"]["states"]] == ["cell 0", "cell 1", "cell 3", "cell 2"]
