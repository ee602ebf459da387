"""The particle representation (``Config.representation = "particles"``): its kernels and loss against
brute force, ESR scoring, the agent and trainer paths it takes, checkpoints, the CLI, more than three
objectives, and learned distributions against the exact ones."""
from __future__ import annotations

import json
import multiprocessing as mp
import subprocess
import sys

import numpy as np
import pytest
import torch

import mocdqn
from mocdqn.core import Support
from mocdqn.learn import particles
from mocdqn.learn.hyperparameters import ConfigError
from mocdqn.learn.trainer import Trainer, new_agent


def _brute_pairwise(x, y, kernel):
    diff = x.unsqueeze(-2) - y.unsqueeze(-3)
    sq = (diff ** 2).sum(-1)
    if kernel == "energy":
        return (-torch.sqrt(sq + 1e-8)).mean((-1, -2))
    return sum(torch.exp(-sq / (2 * h * h)) for h in particles.GAUSSIAN_BANDWIDTHS).mean((-1, -2))


@pytest.mark.parametrize("kernel", ["energy", "gaussian"])
def test_the_pairwise_kernel_mean_matches_brute_force(kernel):
    g = torch.Generator().manual_seed(0)
    x = torch.randn(3, 4, 9, 5, generator=g, dtype=torch.float64)
    y = torch.randn(3, 4, 7, 5, generator=g, dtype=torch.float64)
    assert torch.allclose(particles.pairwise(x, y, kernel), _brute_pairwise(x, y, kernel), atol=1e-10)


def test_the_energy_loss_is_zero_for_equal_sets_positive_otherwise_with_finite_gradients_at_coinciding_points():
    g = torch.Generator().manual_seed(1)
    y = torch.randn(2, 16, 3, generator=g)
    assert particles.mmd_loss(y.clone(), y).abs().max() < 1e-3
    x = (y + 0.5).requires_grad_(True)
    loss = particles.mmd_loss(x, y)
    assert bool((loss > 0.1).all())
    # a terminal target: N copies of one reward, and predictions on it
    point = torch.zeros(1, 8, 3)
    z = torch.zeros(1, 8, 3, requires_grad=True)
    particles.mmd_loss(z, point).sum().backward()
    assert torch.isfinite(z.grad).all()


def test_the_energy_distance_is_a_metric_between_weighted_point_sets():
    x = np.array([[11.0, 1.0], [1.0, 11.0]])
    assert particles.energy_distance(x, np.array([0.5, 0.5]), x[[0, 1, 1, 0]], None) == pytest.approx(0.0, abs=1e-12)
    assert particles.energy_distance(x, None, np.array([[6.0, 6.0]]), None) == pytest.approx(2 * np.sqrt(50) - np.sqrt(200) / 2)


def test_binned_points_put_each_on_its_nearest_atom():
    support = Support(v_min=[0, 0], v_max=[10, 4], n_atoms=[11, 5])
    z = np.array([[[0.2, 0.1], [9.7, 3.6], [5.4, 2.4], [-3.0, 9.0]]])        # [1, N=4, d=2]
    probs = particles.binned(z, support)[0]
    assert probs.sum() == pytest.approx(1.0)
    for point in ([0, 0], [10, 4], [5, 2], [0, 4]):
        k = int(np.flatnonzero((support.atoms == point).all(1))[0])
        assert probs[k] == pytest.approx(0.25), point
    four = particles.binned(np.array([[[0.1, 0.9, 0.2, 0.8], [1.0, 1.0, 0.0, 0.0]]]), Support(v_min=[0] * 4, v_max=[1] * 4,
                                                                                               n_atoms=[2] * 4))
    assert four.shape == (1, 16) and four[0, 0b0101] == four[0, 0b1100] == pytest.approx(0.5)   # any number of objectives
    with pytest.raises(ValueError, match="z: points of 3 objectives on a support of 2"):
        particles.binned(np.zeros((4, 3)), support)


def test_scores_are_the_mean_utility_of_the_translated_points_for_every_learner_and_across_learners():
    us = [mocdqn.utility("product", 2), mocdqn.utility("weighted:w=0.3,0.7", 2)]
    g = torch.Generator().manual_seed(2)
    z = torch.rand(2, 3, 4, 5, 2, generator=g) * 10                    # [M, B, A, N, d]
    accrued, t, gamma = torch.rand(3, 2, generator=g), torch.tensor([0, 1, 4]), torch.tensor([0.9, 0.8])
    own = particles.scores(z, accrued, t, gamma, us)
    across = particles.scores(z, accrued, t, gamma, us, across=True)
    for m in range(2):
        for j in range(2):
            for b in range(3):
                ret = accrued[b] + gamma ** t[b].float() * z[j, b]             # [A, N, d]
                want = us[m](ret.double()).mean(-1).float()
                assert torch.allclose(across[m, b, j], want, atol=1e-4)
                if m == j:
                    assert torch.allclose(own[m, b], want, atol=1e-4)


def test_a_particle_agent_has_n_times_d_outputs_per_action_and_refuses_multi_step_targets():
    task = mocdqn.make_task("toy")
    cfg = mocdqn.default_config("toy", representation="particles", n_particles=16)
    agent = new_agent(task, ["product"], cfg)
    assert agent.network.n_atoms == 16 * 2 and agent.particle_based
    with pytest.raises(ConfigError, match="n_step"):
        new_agent(task, ["product"], cfg.replace(n_step=3))
    with pytest.raises(ConfigError, match="n_particles"):
        mocdqn.default_config("toy", representation="particles", n_particles=1)
    with pytest.raises(ConfigError, match="representation"):
        mocdqn.default_config("toy", representation="quantiles")


def test_six_objectives_train_with_a_support_box_and_answer_pairs_of_objectives(tmp_path):
    task = mocdqn.make_task("fruit-tree", objectives="0,1,2,3,4,5")
    cfg = mocdqn.default_config(task.name, representation="particles", n_particles=8, learning_starts=64,
                                eval_every=10**6, hidden=(32,))
    agent = new_agent(task, ["product"], cfg)
    assert agent.support.n_total <= 200_000 and agent.atoms is None
    trainer = Trainer(agent, seed=0)
    trainer.run(400)
    assert trainer.gradient_steps > 0 and np.isfinite(trainer.last_stats.loss).all()
    dist = agent.return_distribution(task.observation(task.initial_state()))
    assert dist.particles.shape == (task.n_actions, 8, 6)
    assert dist.probs.shape == (task.n_actions, agent.support.n_total) and np.allclose(dist.probs.sum(1), 1.0)
    pair = dist.marginal(0, [2, 5])
    assert pair.shape == (agent.support.n_atoms[2], agent.support.n_atoms[5]) and pair.sum() == pytest.approx(1.0)
    assert np.allclose(pair, agent.support.marginal(dist.probs[0], [2, 5]))      # the joint's binning, marginalised
    assert np.allclose(dist.expected_return, dist.particles.mean(1))
    assert "particles" in dist.to_json() and "probs" not in dist.to_json()
    # trained with a checkpoint directory: its timeline holds the points, the checkpoint loads with the same ones
    from mocdqn.io.checkpoint import load_timeline
    from mocdqn.training import train_run
    run = train_run(task, ["ggi:w=6,5,4,3,2,1"], steps=300, seed=0, config=cfg, out=tmp_path / "six")
    tl = load_timeline(tmp_path / "six")
    assert tl.probs is None and tl.particles.shape == (2, 1, task.n_actions, 8, 6)     # at 0 and at the end
    again = mocdqn.load(tmp_path / "six").return_distribution(task.observation(task.initial_state()))
    mine = run.agent.return_distribution(task.observation(task.initial_state()))
    assert np.allclose(again.particles, mine.particles) and np.allclose(tl.particles[-1, 0], mine.particles, atol=0.05)


def test_distributed_and_conditioned_particle_agents_train_and_score_each_learner_by_its_own_utility():
    task = mocdqn.make_task("toy")
    cfg = mocdqn.default_config("toy", representation="particles", n_particles=8, eval_every=10**6)
    for bootstrap in ("own", "all"):
        agent = new_agent(task, ["product", "weighted:w=0.9,0.1"], cfg.replace(bootstrap_from=bootstrap))
        trainer = Trainer(agent, seed=0)
        trainer.run(300)
        assert np.isfinite(trainer.last_stats.loss).all()
        obs = np.stack([task.observation(task.initial_state())])
        q = agent.scores(obs, np.zeros((1, 2)), np.array([0]))                    # [M, 1, A]
        for m in range(2):
            d = agent.return_distribution(obs[0], learner=m)
            assert np.allclose(q[m, 0].numpy(), d.expected_utility, atol=1e-4)
    agent = new_agent(task, [], cfg, conditioning="weighted:w=simplex")
    trainer = Trainer(agent, seed=0)
    trainer.run(300)
    assert np.isfinite(trainer.last_stats.loss).all()
    a = agent.return_distribution(task.observation(task.initial_state()), utility="weighted:w=0.9,0.1")
    assert a.answered_by == "conditioned" and np.isfinite(a.expected_utility).all()


def test_a_particle_checkpoint_loads_with_the_same_points_and_resumes(tmp_path):
    from mocdqn.training import train_run

    task = mocdqn.make_task("toy")
    cfg = mocdqn.default_config("toy", representation="particles", n_particles=8, eval_every=200)
    result = train_run(task, ["product"], steps=400, seed=3, config=cfg, out=tmp_path / "run", resumable=True)
    loaded = mocdqn.load(tmp_path / "run")
    assert loaded.config.representation == "particles" and loaded.n_particles == 8
    obs = task.observation(task.initial_state())
    a, b = result.agent.return_distribution(obs), loaded.return_distribution(obs)
    assert np.array_equal(a.particles, b.particles) and np.array_equal(a.expected_utility, b.expected_utility)
    more = train_run(task, ["product"], steps=600, seed=3, config=cfg, out=tmp_path / "run", resume=True, resumable=True)
    assert more.agent.steps == 600


def test_the_cli_trains_a_particle_agent_and_inspects_it(tmp_path):
    out = tmp_path / "p"
    run = subprocess.run([sys.executable, "-m", "mocdqn.cli", "train", "toy", "--utility", "product", "--steps", "600",
                          "--representation", "particles", "--n-particles", "8", "--out", str(out), "--no-progress"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    held = json.loads((out / "config.json").read_text())
    assert held["config"]["representation"] == "particles" and held["network"]["n_atoms"] == 16
    look = subprocess.run([sys.executable, "-m", "mocdqn.cli", "inspect", str(out), "--state", "0", "--truth"],
                          capture_output=True, text=True)
    assert look.returncode == 0, look.stderr
    assert "8 particles" in look.stdout and "energy distance" in look.stdout, look.stdout
    bad = subprocess.run([sys.executable, "-m", "mocdqn.cli", "train", "toy", "--utility", "product", "--steps", "10",
                          "--representation", "particle", "--out", str(tmp_path / "q")], capture_output=True, text=True)
    assert bad.returncode != 0 and "representation" in bad.stderr and "particles" in bad.stderr


def _toy_particles(seed: int) -> dict:
    torch.set_num_threads(1)
    import mocdqn
    from mocdqn.evaluation import true_return_distribution
    from mocdqn.learn.particles import energy_distance
    from mocdqn.training import train_run

    task = mocdqn.make_task("toy")
    cfg = mocdqn.default_config("toy", representation="particles", n_particles=32, eval_every=10**6)
    result = train_run(task, ["product"], steps=2 * 1250, seed=seed, config=cfg)
    agent, s0 = result.agent, task.initial_state()
    dist = agent.return_distribution(task.observation(s0))
    ed = []
    for a in range(task.n_actions):
        pts, w = true_return_distribution(agent, s0, a)
        ed.append(energy_distance(dist.particles[a], None, pts, w))
    return {"seed": seed, "greedy": dist.greedy_action, "energy": ed, "esr": result.evaluations[0].greedy.esr}


@pytest.mark.slow
def test_toy_particles_learn_the_true_distributions_within_a_small_energy_distance():
    """The paper's toy protocol (1,250 two-step episodes), product: the learned points of Z(s0, a) within
    energy distance 0.1 of the exact distribution for both actions (the scale: a point mass at Z(s0, a1)'s
    mean is 7.07 from it; 32 particles, seeds 0-2 measured 0.0004-0.0005 for a0 and 0.004-0.051 for a1),
    and the ESR-optimal first action, for at least 2 of 3 seeds."""
    with mp.get_context("spawn").Pool(2) as pool:
        results = pool.map(_toy_particles, [0, 1, 2], chunksize=1)
    good = [r for r in results if r["greedy"] == 0 and max(r["energy"]) <= 0.1]
    assert len(good) >= 2, results
    assert all(r["esr"] == pytest.approx(15.0) for r in good), results
