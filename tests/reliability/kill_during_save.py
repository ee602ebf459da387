"""Child process of test_faults: load a checkpoint, change it, save it again, and SIGKILL itself at one
point of that save, the way a training worker dies when it is killed while checkpointing.

    python -m tests.reliability.kill_during_save DIR STAGE

It exits with code 3 if the save ends without reaching ``STAGE`` (so -9 proves where it died).
"""
from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import torch

# stage -> (the file operation of mocdqn.checkpoint.save it dies in, which call of it: 1 weights, 2 config.json)
STAGES = {
    "weights-half-written": ("write", 1),      # half of the new weights' temporary file is on disk
    "weights-not-renamed": ("replace", 1),     # the new weights are written in full, not yet renamed
    "config-half-written": ("write", 2),       # new weights in place, config.json's replacement half written
    "config-not-renamed": ("replace", 2),      # ... written in full, not yet renamed over config.json
    "old-weights-not-deleted": ("unlink", 1),  # config.json names the new weights, the old file is still there
}


def die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


class HalfThenDie:
    """A file that writes half of what it is given, makes it durable, and kills the process."""

    def __init__(self, f):
        self._f = f

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self._f.__exit__(*exc)

    def write(self, data: bytes) -> int:
        self._f.write(data[: len(data) // 2])
        self._f.flush()
        os.fsync(self._f.fileno())
        die()
        return 0

    def __getattr__(self, name):
        return getattr(self._f, name)


def arm(stage: str) -> None:
    """Patch the file operations mocdqn.checkpoint uses (this process does nothing else) to die at ``stage``."""
    operation, nth = STAGES[stage]
    calls = {"write": 0, "replace": 0, "unlink": 0}
    real_fdopen, real_replace, real_unlink = os.fdopen, os.replace, Path.unlink

    def fdopen(fd, *args, **kwargs):
        f = real_fdopen(fd, *args, **kwargs)
        calls["write"] += 1
        return HalfThenDie(f) if operation == "write" and calls["write"] == nth else f

    def replace(src, dst):
        calls["replace"] += 1
        if operation == "replace" and calls["replace"] == nth:
            die()
        return real_replace(src, dst)

    def unlink(path, *args, **kwargs):
        calls["unlink"] += 1
        if operation == "unlink" and calls["unlink"] == nth:
            die()
        return real_unlink(path, *args, **kwargs)

    os.fdopen, os.replace, Path.unlink = fdopen, replace, unlink


def main(directory: str, stage: str) -> int:
    import mocdqn

    torch.set_num_threads(1)
    agent = mocdqn.load(directory)
    agent.steps += 1                          # a new weights file name, as training writes
    with torch.no_grad():
        for p in agent.network.parameters():
            p.add_(0.5)
    arm(stage)
    mocdqn.save(agent, directory)
    return 3


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
