"""One measurement of benchmarks/throughput.py, run in its own process against whichever mocdqn is first on
``sys.path`` (this checkout, or an older version extracted from its git tag), so that before and after are
measured side by side by the same code.

    python benchmarks/_throughput_worker.py '<json job>'    # prints one JSON line

Uses only what every measured version has: ``make_task``, ``default_config``, ``Trainer`` (``run``,
``sample``, ``update``), ``train_run`` (``on_eval``, ``should_stop``).
"""
from __future__ import annotations

import json
import os
import sys
import time


def main() -> None:
    job = json.loads(sys.argv[1])
    import torch

    torch.set_num_threads(job["threads"])
    import mocdqn
    from mocdqn.learn.trainer import Trainer, new_agent

    task = mocdqn.make_task(job["env"], **job.get("task", {}))
    support = mocdqn.Support(**job["support"]) if job.get("support") else None
    out: dict = {"version": getattr(mocdqn, "__version__", "?"), "path": os.path.dirname(mocdqn.__file__),
                 "threads": torch.get_num_threads()}
    if job["mode"] == "throughput":
        # env steps/s of the training loop as it runs (acting, replay, updates; no evaluation)
        config = mocdqn.default_config(task.name, **job.get("config", {}))
        trainer = Trainer(new_agent(task, job["utilities"], config, support, seed=job["seed"]), seed=job["seed"])
        t0 = time.perf_counter()
        trainer.run(job["steps"], evaluate_at_end=False)
        wall = time.perf_counter() - t0
        out.update(steps=job["steps"], wall_s=wall, steps_per_s=job["steps"] / wall,
                   gradient_steps=trainer.gradient_steps)
        # ms per update alone, on batches of the replay the run filled
        # (as the loop does them: with the next step's targets overlapped where the version does that)
        step = job["steps"]
        overlapped = getattr(trainer, "overlapping", False)

        def one() -> None:
            if overlapped:
                trainer.update_overlapped(step)
            else:
                trainer.update(trainer.sample(step))

        for _ in range(10):
            one()
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(job["updates"]):
                one()
            best = min(best, (time.perf_counter() - t0) / job["updates"] * 1e3)
        out["ms_per_update"] = best
        out["overlapped"] = overlapped
    else:
        # wall-clock until every learner's greedy policy is at 0.99 of its exact optimum (evaluation included)
        from mocdqn.training import train_run

        config = mocdqn.default_config(task.name, **{**job.get("config", {}), "eval_every": job["eval_every"]})
        state = {"reached": None, "last": None}
        t0 = time.perf_counter()

        def on_eval(step, evs):
            worst = min(e.fraction_greedy for e in evs)
            state["last"] = (step, worst)
            if state["reached"] is None and worst >= 0.99:
                state["reached"] = (step, time.perf_counter() - t0)

        train_run(task, job["utilities"], steps=job["max_steps"], seed=job["seed"], config=config, support=support,
                  on_eval=on_eval, should_stop=lambda: state["reached"] is not None)
        out.update(reached=state["reached"], last=state["last"], wall_s=time.perf_counter() - t0)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
