"""Agents the dashboard can show: shipped (``agents/<id>/``), user checkpoints and finished runs.

Checkpoint directories are read with :func:`mocdqn.load`; a folder that is missing, half
written or corrupt is skipped (and retried on the next scan), never fatal.
"""
from __future__ import annotations

import logging
import os
import re
import threading
from dataclasses import dataclass, field
from pathlib import Path

import mocdqn
from mocdqn.io.checkpoint import CONFIG_NAME

from .errors import BadPath, Invalid, NotFound, OutsideFolder

log = logging.getLogger("app.registry")

TIMELINE_NAME = "timeline.safetensors"

SHIPPED_TITLES = {
    "toy-product": "Toy MO-MDP, product utility",
    "dst-deadlines": "Deep-Sea-Treasure, debt 20, deadlines 15..19 (Distributed MO-CDQN)",
    "fruit-tree-3-product": "Fruit-Tree depth 7, 3 objectives, product utility",
    "fruit-tree-2-table1": "Fruit-Tree depth 7, 2 objectives, u1..u5 (Distributed MO-CDQN)",
}


@dataclass
class AgentEntry:
    """One loaded agent. ``lock`` serialises inference: a Task's model caches are not thread-safe."""

    id: str
    agent: mocdqn.Agent
    source: str                 # "shipped" | "checkpoint" | "run"
    directory: Path             # absolute
    display_path: str           # as shown to clients (relative to its root)
    title: str
    mtime: float
    lock: threading.RLock = field(default_factory=threading.RLock)

    @property
    def has_timeline(self) -> bool:
        return (self.directory / TIMELINE_NAME).is_file()

    @property
    def token(self) -> tuple:
        """Changes whenever the entry is reloaded: part of every cache key about this agent."""
        return (self.id, str(self.directory), self.mtime, self.agent.steps)

    def info(self) -> dict:
        a = self.agent
        task = a.task
        algorithm = a.algorithm if a.algorithm in ("mo-cdqn", "conditioned") else "distributed"
        u = a.utility.to_json()
        return {
            "id": self.id, "title": self.title, "env": task.name, "map": task.map,
            "objectives": list(task.objective_names), "objective_indices": list(task.objectives),
            "gamma": list(task.gamma), "n_actions": task.n_actions, "action_names": list(task.action_names),
            "utility": u, "learners": [lr.to_json() for lr in a.learners], "support": a.support.to_json(),
            "algorithm": algorithm, "steps": int(a.steps), "source": self.source, "path": self.display_path,
            "has_timeline": self.has_timeline,
            "conditioning": None if a.conditioning is None else a.conditioning.to_json(),
        }


def _mtime(directory: Path) -> float:
    try:
        return (directory / CONFIG_NAME).stat().st_mtime
    except OSError:
        return -1.0


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "agent"


class Registry:
    """Id -> AgentEntry, thread-safe. Shipped agents are re-scanned on listing (they appear while training)."""

    def __init__(self, agents_dir: Path, checkpoints_dir: Path):
        self.agents_dir = Path(agents_dir)
        self.checkpoints_dir = Path(checkpoints_dir)
        self._entries: dict[str, AgentEntry] = {}
        self._lock = threading.RLock()

    # ------------------------------------------------------------------ queries
    def list(self) -> list[AgentEntry]:
        self.scan_shipped()
        with self._lock:
            return list(self._entries.values())

    def get(self, agent_id: str) -> AgentEntry:
        with self._lock:
            entry = self._entries.get(agent_id)
        if entry is None:
            self.scan_shipped()
            with self._lock:
                entry = self._entries.get(agent_id)
        if entry is None:
            known = ", ".join(sorted(self._entries)) or "none loaded"
            raise NotFound("agent", f"agent: unknown agent {agent_id!r}; known: {known}")
        return entry

    def __len__(self) -> int:
        with self._lock:
            return len(self._entries)

    # ------------------------------------------------------------------ loading
    def scan_shipped(self) -> None:
        """(Re)load every ``agents_dir/<id>/`` with a config.json that is new or changed; skip broken ones."""
        try:
            children = sorted(p for p in self.agents_dir.iterdir() if p.is_dir())
        except OSError:
            return  # no agents folder (yet)
        for directory in children:
            mtime = _mtime(directory)
            if mtime < 0:
                continue
            agent_id = slug(directory.name)
            with self._lock:
                current = self._entries.get(agent_id)
            if current is not None and current.mtime == mtime:
                continue
            try:
                agent = mocdqn.load(directory)
            except Exception as e:  # noqa: BLE001 - a half-written or foreign folder must not stop the server
                log.warning("skipping shipped agent %s: %s", directory, e)
                continue
            title = SHIPPED_TITLES.get(agent_id, _title(agent))
            self._put(AgentEntry(agent_id, agent, "shipped", directory.resolve(), f"agents/{directory.name}",
                                 title, mtime))

    def resolve_checkpoint_path(self, path: str) -> Path:
        """A client-given directory inside ``checkpoints_dir``, refused when it could escape it."""
        if not isinstance(path, str) or not path.strip():
            raise BadPath("path", "path: give a directory relative to the checkpoints folder, e.g. 'dst-run'")
        if "\x00" in path:
            raise BadPath("path", "path: must not contain NUL characters")
        p = Path(path)
        if p.is_absolute() or path.startswith(("/", "\\", "~")):
            raise BadPath("path", f"path: must be relative to the checkpoints folder, got the absolute path {path!r}")
        if any(part == ".." for part in p.parts) or "\\" in path:
            raise BadPath("path", f"path: must stay inside the checkpoints folder ('..' and '\\' are not "
                                        f"allowed; separate folders with '/'), got {path!r}")
        if len(path) > 1024:
            raise BadPath("path", f"path: at most 1024 characters, got {len(path)}")
        root = self.checkpoints_dir.resolve()
        try:
            target = (root / p).resolve()    # follows symlinks: an escaping link ends outside root
        except (OSError, RuntimeError) as e:  # a name too long for the file system, a symlink loop
            raise BadPath("path", f"path: cannot be resolved ({e.strerror if isinstance(e, OSError) else e})") from None
        if target != root and root not in target.parents:
            raise OutsideFolder("path", f"path: {path!r} leads outside the checkpoints folder (a symbolic link?); "
                                        "only directories inside it can be loaded")
        return target

    def _refuse_escaping_links(self, directory: Path, path: str) -> None:
        """The directory is inside the folder; so must be every file in it (config.json may name any of them)."""
        root = self.checkpoints_dir.resolve()
        try:
            links = [child for child in directory.iterdir() if child.is_symlink()]
        except OSError as e:
            raise OutsideFolder("path", f"path: {path!r} cannot be listed ({e.strerror})") from None
        for link in links:
            try:
                inside = root in link.resolve().parents
            except (OSError, RuntimeError):     # a symlink loop
                inside = False
            if not inside:
                raise OutsideFolder("path", f"path: {path!r} holds {link.name!r}, a symbolic link leading outside the "
                                            "checkpoints folder; only files inside it can be loaded")

    def load_checkpoint(self, path: str) -> AgentEntry:
        directory = self.resolve_checkpoint_path(path)
        try:
            is_checkpoint = directory.is_dir() and (directory / CONFIG_NAME).is_file()
        except OSError:
            is_checkpoint = False
        if not is_checkpoint:
            raise NotFound("path", f"path: {path!r} is not a checkpoint directory under the checkpoints folder "
                                        f"(it needs {CONFIG_NAME} and a weights-*.safetensors file)")
        self._refuse_escaping_links(directory, path)
        try:
            agent = mocdqn.load(directory)
        except mocdqn.CheckpointError as e:
            root = str(self.checkpoints_dir.resolve())
            message = str(e).replace(root + os.sep, "")
            raise Invalid("path", f"path: corrupt checkpoint: {message}") from None
        rel = directory.relative_to(self.checkpoints_dir.resolve()).as_posix()
        entry = AgentEntry(f"ckpt-{slug(rel)}", agent, "checkpoint", directory, rel, f"{rel} ({_title(agent)})",
                           _mtime(directory))
        self._put(entry)
        return entry

    def register_directory(self, agent_id: str, directory: Path, source: str, display: str) -> AgentEntry:
        """Load a checkpoint the server itself wrote (a finished run)."""
        agent = mocdqn.load(directory)
        entry = AgentEntry(agent_id, agent, source, Path(directory).resolve(), display, f"{display} ({_title(agent)})",
                           _mtime(Path(directory)))
        self._put(entry)
        return entry

    def remove(self, agent_id: str) -> None:
        """Forget an agent (a deleted run's); requests already holding its entry finish with it."""
        with self._lock:
            self._entries.pop(agent_id, None)

    def _put(self, entry: AgentEntry) -> None:
        with self._lock:
            self._entries[entry.id] = entry


def _title(agent: mocdqn.Agent) -> str:
    task = agent.task
    kind = "MO-CDQN" if agent.n_learners == 1 else f"Distributed MO-CDQN, {agent.n_learners} learners"
    where = task.name + (f" ({task.map})" if task.map and task.map != "default" else "")
    if agent.conditioning is not None:
        return f"{where} [{', '.join(task.objective_names)}], conditioned on {agent.conditioning.spec}"
    return f"{where} [{', '.join(task.objective_names)}], {agent.utility.spec if agent.n_learners == 1 else kind}"
