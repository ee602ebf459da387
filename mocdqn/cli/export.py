"""``mocdqn export``: a checkpoint for inference only (no target network or trainer state)."""
from __future__ import annotations

import shutil
from pathlib import Path

from ..io.checkpoint import CONFIG_NAME, TIMELINE_NAME, load, read_config, save
from .args import CLIError


def add_parser(sub) -> None:
    exp = sub.add_parser("export", help="copy a checkpoint for inference only (no target network; with its "
                                        "timeline and logs), e.g. to ship it")
    exp.add_argument("dir", help="checkpoint directory to read")
    exp.add_argument("out", help="directory to write (created; must not hold another checkpoint)")
    exp.set_defaults(run=cmd_export)


def cmd_export(args) -> int:
    src, out = Path(args.dir), Path(args.out)
    if out.resolve() == src.resolve():
        raise CLIError("out: must differ from dir")
    if (out / CONFIG_NAME).exists():
        raise CLIError(f"out: {out} already holds a checkpoint; remove it first")
    agent = load(src)
    extra = {k: v for k, v in read_config(src).items() if k in ("episodes", "evaluations")}
    save(agent, out, extra=extra)
    for name in (TIMELINE_NAME, "metrics.jsonl", "eval.csv"):
        if (src / name).is_file():
            shutil.copyfile(src / name, out / name)
    size = sum(f.stat().st_size for f in out.iterdir() if f.is_file())
    print(f"wrote {out} ({size / 2**20:.1f} MiB, {agent.n_learners} learner(s), {agent.steps} steps)")
    return 0
