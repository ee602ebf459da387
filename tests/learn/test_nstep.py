"""n-step targets cut at each learner's own greedy policy (Config.n_step)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.learn.agent import Agent
from mocdqn.learn.replay import Batch
from mocdqn.learn.targets import categorical_targets, nstep_targets
from mocdqn.learn.trainer import Trainer, new_agent

DEADLINES = ["dst-debt:debt=20,deadline=17", "dst-debt:debt=20,deadline=19"]


def walk(utilities, steps: int, seed: int = 0, n_step: int = 3) -> Trainer:
    """A trainer whose replay holds ``steps`` transitions of a seeded random walk on DST
    (episodes end at treasures); untrained, so its target network equals the online one."""
    task = mocdqn.make_task("dst")
    cfg = mocdqn.default_config(task.name, n_step=n_step, relabel_fraction=0.0)
    tr = Trainer(new_agent(task, utilities, cfg, seed=seed), seed=seed)
    rng = np.random.default_rng(seed)
    env = task.make_env()
    obs, _ = env.reset(seed=seed)
    acc, t = np.zeros(2), 0
    for _ in range(steps):
        # mostly right and down, so episodes reach treasures, sometimes the learner's own choice
        a = tr.agent.act(obs, acc, t) if rng.random() < 0.4 else int(rng.choice([1, 1, 3]))
        nxt, r, term, trunc, _ = env.step(a)
        r = np.asarray(r, dtype=np.float64)
        tr.replay.add(obs, acc, t, a, r, nxt, bool(term or trunc), terminated=bool(term))
        acc = acc + r
        t += 1
        obs = nxt
        if term or trunc:
            obs, _ = env.reset()
            acc, t = np.zeros(2), 0
    return tr


def batch_of(tr: Trainer, rows) -> Batch:
    rb = tr.replay
    idx = np.asarray(rows)
    return Batch(idx, rb.obs[idx], rb.accrued[idx], rb.t[idx], rb.actions[idx], rb.rewards[idx],
                 rb.next_obs[idx], rb.dones[idx], np.zeros(len(idx), dtype=bool))


def one_step_from(tr: Trainer, row: int, k: int, learner: int = 0) -> torch.Tensor:
    """Phi(r_row + ... + r_{row+k-1} + Z(s_{row+k}, a*)) through the one-step code (DST: gamma = 1)."""
    rb, agent = tr.replay, tr.agent
    last = row + k - 1
    reward = torch.as_tensor(rb.rewards[row:last + 1].sum(0, keepdims=True))
    acc = torch.as_tensor(rb.accrued[last:last + 1] + rb.rewards[last:last + 1])
    t = torch.as_tensor(rb.t[last:last + 1] + 1)
    with torch.no_grad():
        p = torch.softmax(tr.target(agent.features(rb.next_obs[last:last + 1], acc.numpy(), t.numpy())), -1)
    _, target = categorical_targets(agent, p, p, acc, t, reward, torch.as_tensor(rb.dones[last:last + 1]))
    return target[learner, 0]


def reference_chain(tr: Trainer, row: int, n: int, learner: int) -> int:
    """Rewards kept, by the definition: extend while the next stored row is the same episode's
    next step and its action is the learner's greedy action there."""
    rb, h = tr.replay, 1
    while h < n and row + h < rb.size and not rb.dones[row + h - 1]:
        nxt = row + h
        greedy = tr.agent.act(rb.obs[nxt], rb.accrued[nxt], int(rb.t[nxt]), learner=learner)
        if rb.actions[nxt] != greedy:
            break
        h += 1
    return h


@pytest.mark.parametrize("n", [2, 4])
def test_targets_follow_each_stored_chain_while_it_is_the_learners_greedy_policy(n):
    tr = walk(DEADLINES[:1], 80, seed=1, n_step=n)
    rows = np.arange(tr.replay.size)
    with torch.no_grad():
        got = nstep_targets(tr.agent, tr.target, None, tr.replay, batch_of(tr, rows), n)
    lengths = []
    for row in rows:
        h = reference_chain(tr, int(row), n, 0)
        lengths.append(h)
        torch.testing.assert_close(got[0, row], one_step_from(tr, int(row), h), msg=f"row {row}, h {h}")
    # the walk exercises full chains, cut chains, episode ends and the newest row
    assert max(lengths) == n and lengths.count(1) > 0 and tr.replay.dones[:80].sum() >= 2
    assert lengths[-1] == 1


def test_a_non_greedy_action_cuts_the_chain():
    tr = walk(DEADLINES[:1], 80, seed=1)
    rows = [r for r in range(70) if reference_chain(tr, r, 3, 0) == 3]
    assert rows
    row = rows[0]
    with torch.no_grad():
        full = nstep_targets(tr.agent, tr.target, None, tr.replay, batch_of(tr, [row]), 3)
    tr.replay.actions[row + 1] = (tr.replay.actions[row + 1] + 1) % 4
    with torch.no_grad():
        cut = nstep_targets(tr.agent, tr.target, None, tr.replay, batch_of(tr, [row]), 3)
    torch.testing.assert_close(full[0, 0], one_step_from(tr, row, 3))
    torch.testing.assert_close(cut[0, 0], one_step_from(tr, row, 1))
    assert not torch.allclose(cut, full)


def test_each_learner_cuts_its_own_chain():
    """Learner m's row of a two-learner target equals the target of learner m's network alone."""
    tr = walk(DEADLINES, 80, seed=3)
    batch = batch_of(tr, np.arange(80))
    with torch.no_grad():
        both = nstep_targets(tr.agent, tr.target, None, tr.replay, batch, 3)
        for m in range(2):
            alone = Agent(tr.agent.task, tr.agent.support, [tr.agent.utilities[m]], tr.agent.config,
                          network=tr.agent.network.select([m]))
            solo = nstep_targets(alone, tr.target.select([m]), None, tr.replay, batch, 3)
            torch.testing.assert_close(both[m], solo[0])


def test_n_step_training_runs_and_bad_n_is_refused():
    task = mocdqn.make_task("dst")
    cfg = mocdqn.default_config(task.name, n_step=3, learning_starts=50)
    tr = Trainer(new_agent(task, DEADLINES, cfg, seed=0), seed=0)
    tr.run(120, evaluate_at_end=False)
    assert tr.gradient_steps > 0 and np.isfinite(tr.last_stats.loss).all()
    with pytest.raises(mocdqn.ConfigError, match="n_step"):
        mocdqn.default_config(task.name, n_step=0)
    with pytest.raises(mocdqn.ConfigError, match="n_step"):
        mocdqn.default_config(task.name, n_step=64)


def test_a_resume_seam_cuts_the_chain_where_it_lies():
    """A resumed run starts a new episode: rows after the seam are not the continuation."""
    tr = walk(DEADLINES[:1], 80, seed=1)
    rows = [r for r in range(70) if reference_chain(tr, r, 3, 0) == 3]
    row = rows[0]
    for seam, kept in ((row, 1), (row + 1, 2)):
        tr.replay.cut[:] = False
        tr.replay.cut[seam] = True
        with torch.no_grad():
            got = nstep_targets(tr.agent, tr.target, None, tr.replay, batch_of(tr, [row]), 3)
        torch.testing.assert_close(got[0, 0], one_step_from(tr, row, kept), msg=f"seam after row {seam}")
    # a row added after the seam clears its own mark: the ring reuses rows
    tr.replay.position = row
    tr.replay.add(tr.replay.obs[row], tr.replay.accrued[row], int(tr.replay.t[row]), int(tr.replay.actions[row]),
                  tr.replay.rewards[row], tr.replay.next_obs[row], False)
    assert not tr.replay.cut[row]
