r"""The MO-CDQN agent: learned multivariate return distributions and ESR action selection.

At time t with accumulated return :math:`G_{acc} = \sum_{k<t} \gamma^k r_k`, the episode
return if action a is taken is :math:`G_{acc} + \gamma^t Z(s_t, a)` (READING-NOTES item 1:
:math:`\gamma^t`, not the paper's :math:`\gamma^{t+1}`). The agent scores each action by
the expected utility of that translated distribution (Alg. 2) and acts greedily or by a
softmax over those scores.

An agent holds M >= 1 learners (one utility each) computed as one batched network;
M = 1 is single-policy MO-CDQN, M > 1 Distributed MO-CDQN (paper Sec. 4.2).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from .. import algorithms
from ..core import Support
from ..utilities import Conditioning, ConditioningUnion, Utility, UtilityStack, condition, evaluate_many
from ..utilities import utility as make_utility
from . import particles as particles_
from .config import Config
from .hyperparameters import ConfigError
from .network import DistributionNetwork


def translated_atoms(atoms: torch.Tensor, accrued: torch.Tensor, t: torch.Tensor, gamma: torch.Tensor) -> torch.Tensor:
    """Episode returns ``G_acc + gamma^t z`` for every atom.

    Args:
        atoms: ``[K, d]``; accrued: ``[B, d]``; t: ``[B]`` decision times; gamma: ``[d]``.
    Returns:
        ``[B, K, d]``.
    """
    scale = gamma[None, :] ** t.to(gamma.dtype)[:, None]          # [B, d]
    # computed objective-major, [B, d, K], and returned as a [B, K, d] view: an element-wise pass
    # whose innermost axis has d = 2 or 3 entries runs about ten times slower than one over K atoms,
    # and the utility kernels read each objective as a contiguous [B, K] slice
    atoms_by_objective = atoms.t()                                 # [d, K] (contiguous for an agent's atoms)
    return (accrued[:, :, None] + scale[:, :, None] * atoms_by_objective[None]).transpose(1, 2)


def atom_utilities(utilities: Sequence[Utility] | UtilityStack, atoms: torch.Tensor, accrued: torch.Tensor,
                   t: torch.Tensor, gamma: torch.Tensor) -> torch.Tensor:
    """Every learner's utility of every episode return ``G_acc + gamma^t z``: ``[M, B, K]``.

    (Evaluating each distinct ``(G_acc, t)`` of a batch once and gathering was measured too: finding
    the distinct rows costs more than the utility passes it saves at these sizes.)
    """
    return evaluate_many(utilities, translated_atoms(atoms, accrued, t, gamma))


def expected_utilities(probs: torch.Tensor, returns: torch.Tensor, utilities: Sequence[Utility] | UtilityStack) -> torch.Tensor:
    """Expected utility per learner and action.

    Args:
        probs: ``[M, B, A, K]`` distributions; returns: ``[B, K, d]`` translated atoms;
        utilities: M utilities (learner m scalarises with ``utilities[m]``).
    Returns:
        ``[M, B, A]``: ``sum_k p_k u_m(returns_k)``.
    """
    u = evaluate_many(utilities, returns)                            # [M, B, K], one call per utility family
    return expectation(probs, u.to(probs.dtype))


def expectation(probs: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """``sum_k probs[m, b, a, k] u[m, b, k]``: ``[M, B, A, K], [M, B, K] -> [M, B, A]``.

    One batched matrix-vector product for one learner; for several, an element-wise product summed
    over the atoms (a ``[M * B]``-batched product runs a slow path: DST family, M = 5, B = 64, K = 1014:
    1.77 ms against 0.30 ms; M = 1: 0.05 ms against 0.07 ms)."""
    if probs.shape[0] == 1:
        return torch.einsum("mbak,mbk->mba", probs, u)
    return torch.linalg.vecdot(probs, u.unsqueeze(-2))


def softmax_policy(q: torch.Tensor, temperature: float, epsilon: float) -> torch.Tensor:
    """``(1 - epsilon) * softmax(q / temperature) + epsilon * uniform`` over the last axis, max subtracted.

    Illegal actions carry ``q = -inf`` (see :meth:`Agent.scores`) and get probability 0; the
    uniform part covers the legal actions only.
    """
    legal = torch.isfinite(q)
    z = (q - q.max(dim=-1, keepdim=True).values) / temperature
    p = torch.softmax(z, dim=-1)
    uniform = legal.to(p.dtype) / legal.sum(-1, keepdim=True).clamp(min=1)
    return (1.0 - epsilon) * p + epsilon * uniform


#: What `greedy_actions` gives where no legal action has a defined expected utility.
UNDEFINED_ACTION = -1


class UndefinedGreedyAction(ValueError):
    """The greedy policy has no action at a decision point: no legal action has a finite expected utility."""


def greedy_actions(q: torch.Tensor) -> torch.Tensor:
    """ESR-greedy actions of scores ``q [..., A]`` (illegal actions ``-inf``, see :meth:`Agent.scores`): ``[...]``.

    The rule for undefined expected utilities: an action whose E[u] is not finite (NaN, say 0/0 of an
    expression, or +-inf, say r0/r1 with mass on r1 = 0 or log of a non-positive return: the expectation
    does not exist on the learned support) is never chosen; the greedy action is the first best of the
    finite scores. Where no action has a finite score the choice is undefined: `UNDEFINED_ACTION`, never an
    arbitrary action (``argmax`` alone would pick the first NaN).
    """
    finite = torch.isfinite(q)
    best = torch.where(finite, q, torch.full_like(q, float("-inf"))).argmax(-1)
    return torch.where(finite.any(-1), best, torch.full_like(best, UNDEFINED_ACTION))


def mask_illegal(q: torch.Tensor, legal: torch.Tensor) -> torch.Tensor:
    """``q [..., B, A]`` with ``-inf`` where ``legal [B, A]`` is False."""
    return q.masked_fill(~legal, float("-inf"))


def time_feature_count(task, config: Config) -> int:
    """Network inputs encoding the decision time: one scaled number, or one per step (one-hot over
    0..horizon, or thermometer: input k is 1 when t >= k, k = 1..horizon)."""
    if config.time_features == "onehot":
        return task.horizon + 1
    if config.time_features == "thermometer":
        return task.horizon
    return 1


def network_dims(task, support: Support, n_learners: int, config: Config,
                 conditioning: Conditioning | ConditioningUnion | None = None) -> dict:
    """The `DistributionNetwork` arguments of an agent; a checkpoint's weights are checked against
    them before any network is allocated."""
    n_theta = conditioning.dim if conditioning is not None else 0
    return {"n_learners": n_learners,
            "n_in": task.n_features + task.n_objectives + time_feature_count(task, config) + n_theta,
            "n_actions": task.n_actions, "n_atoms": output_width(task.n_objectives, support, config),
            "hidden": tuple(config.hidden)}


def output_width(d: int, support: Support, config: Config) -> int:
    """Network outputs per learner and action: the grid's K logits, or ``n_particles * d`` coordinates."""
    return config.n_particles * d if config.representation == "particles" else support.n_total


def check_representation(config: Config, conditioning=None) -> None:
    """What the particle representation does not combine with, refused in one line."""
    if config.representation != "particles":
        return
    if config.n_step > 1:
        raise ConfigError("n_step: the particle representation learns from one-step targets; use n_step 1 "
                          "(multi-step targets are implemented for the categorical grid)")


@dataclass(frozen=True)
class Learner:
    """One learner of an agent: its index and the utility it was trained for."""

    index: int
    utility: Utility

    def to_json(self) -> dict:
        return {"index": self.index, "utility": self.utility.to_json(), "spec": self.utility.spec}


@dataclass(frozen=True)
class ReturnDistribution:
    """The learned future-return distribution per action at one (state, accrued, t)."""

    probs: np.ndarray               # [A, K] (a particle agent: its points binned on the support's grid)
    atoms: np.ndarray | None        # [K, d] support atoms (future return Z, not yet translated)
    expected_return: np.ndarray     # [A, d]  E[Z(s, a)]
    expected_utility: np.ndarray    # [A]     E[u(G_acc + gamma^t Z(s, a))]
    greedy_action: int | None       # None: no legal action has a finite E[u] (`greedy_actions`' rule)
    learner: int                    # which learner's distributions these are
    learner_utility: Utility        # the utility that learner was trained for (a conditioned agent: the one whose
                                    # parameters its network was given)
    utility: Utility                # the utility that scored the actions
    answered_by: str                # "learner" (trained for it), "conditioned" (a conditioned agent, inside its
                                    # ranges), "nearest-learner", "nearest-conditioned" or "rescalarised"
    accrued: np.ndarray             # [d]
    t: int
    legal: np.ndarray               # [A] bool: actions allowed at this state (greedy_action is one of them)
    support: Support
    objective_names: tuple[str, ...]
    action_names: tuple[str, ...]
    caveat: str | None = None       # why a conditioned agent's answer is not its own (the utility is outside its ranges)
    particles: np.ndarray | None = None   # [A, N, d] a particle agent's points (future returns), else None

    def marginal(self, action: int, objectives: Sequence[int]) -> np.ndarray:
        """Marginal over ``objectives`` of action's distribution, ``[n_o0, n_o1, ...]`` on the support's axes
        (a particle agent's points binned there)."""
        return self.support.marginal(self.probs[action], objectives)

    def to_json(self, include_probs: bool = True) -> dict:
        out: dict[str, Any] = {
            "objective_names": list(self.objective_names),
            "action_names": list(self.action_names),
            "support": self.support.to_json(),
            "accrued": self.accrued.tolist(),
            "t": self.t,
            "learner": self.learner,
            "learner_utility": self.learner_utility.to_json(),
            "utility": self.utility.to_json(),
            "answered_by": self.answered_by,
            "caveat": self.caveat,
            "greedy_action": self.greedy_action,
            "actions": [
                {"action": a, "name": self.action_names[a], "legal": bool(self.legal[a]),
                 "expected_return": self.expected_return[a].tolist(),
                 "expected_utility": float(self.expected_utility[a])}
                for a in range(len(self.action_names))
            ],
        }
        if include_probs and self.particles is None:   # a particle agent: its points
            out["probs"] = self.probs.tolist()
        if self.particles is not None:
            out["representation"] = "particles"
            if include_probs:
                out["particles"] = self.particles.tolist()
        return out


class Agent:
    """M learners over one task and support, computed by one batched network.

    Built by :func:`mocdqn.train` or loaded with :func:`mocdqn.load`.
    """

    def __init__(self, task, support: Support, utilities: Sequence[Utility], config: Config,
                 network: DistributionNetwork | None = None, *, seed: int = 0, steps: int = 0,
                 algorithm: str | None = None, metadata: dict | None = None,
                 conditioning: Conditioning | ConditioningUnion | str | None = None):
        if support.n_objectives != task.n_objectives:
            raise ValueError(f"support: has {support.n_objectives} objectives, the task has {task.n_objectives}")
        #: a conditioned agent: one network, ``Z(s, a | G_acc, t, theta)`` for every theta of these ranges
        self.conditioning = None if conditioning is None else condition(conditioning, task.n_objectives)
        if self.conditioning is not None:
            if utilities and [make_utility(u, task.n_objectives) for u in utilities] != [self.conditioning.home]:
                raise ValueError("utilities: a conditioned agent has one network; leave utilities empty (its learner "
                                 "is the conditioning's centre, " + self.conditioning.home.spec + ")")
            utilities = [self.conditioning.home]
            algorithm = "conditioned"
        if not utilities:
            raise ValueError("utilities: at least one utility is needed")
        self.task = task
        self.support = support
        self.utilities = tuple(make_utility(u, n_objectives=task.n_objectives) for u in utilities)
        #: every learner's utility as one batched evaluation (its parameter tensors built once)
        self.utility_stack = UtilityStack(self.utilities)
        self._learner_stacks = tuple(UtilityStack([u]) for u in self.utilities)
        self.config = config
        self.seed = seed
        self.steps = steps
        self.algorithm = "conditioned" if self.conditioning is not None else algorithms.choose(algorithm, len(self.utilities))
        self.metadata = dict(metadata or {})
        self.n_time_features = time_feature_count(task, config)
        check_representation(config, self.conditioning)
        #: the particle representation (config.representation "particles"): N points per action
        self.particle_based = config.representation == "particles"
        self.n_particles = config.n_particles if self.particle_based else None
        dims = network_dims(task, support, len(self.utilities), config, self.conditioning)
        self.n_inputs = dims["n_in"]
        if network is None:
            network = DistributionNetwork(**dims, generator=torch.Generator().manual_seed(seed))
        self.network = network
        # [K, d], stored objective-major (see translated_atoms); a particle agent scores its points, not
        # atoms (its support is the output scale and the display's axes)
        self.atoms = None if self.particle_based else support.atoms_tensor(torch.float32).t().contiguous().t()
        self.gamma = torch.tensor(task.gamma, dtype=torch.float32)
        # accrued returns enter the network on the scale of the grid
        self.return_scale = torch.tensor(
            [max(abs(lo), abs(hi), 1e-6) for lo, hi in zip(support.v_min, support.v_max)], dtype=torch.float32)

    # ----------------------------------------------------------------- learners
    @property
    def n_learners(self) -> int:
        return len(self.utilities)

    @property
    def learners(self) -> list[Learner]:
        return [Learner(i, u) for i, u in enumerate(self.utilities)]

    @property
    def utility(self) -> Utility:
        """The (first) learner's utility; single-policy agents have exactly one."""
        return self.utilities[0]

    def resolve(self, utility=None, learner: int | None = None) -> tuple[int, Utility, str]:
        """Which learner answers for ``utility``, and how.

        Returns ``(learner index, utility used to score actions, answered_by)``: a learner
        trained for exactly this utility answers as ``"learner"``; otherwise the learner of
        the same utility family nearest in parameters answers, its distributions
        re-scored by the requested utility (``"nearest-learner"``), or, with no learner of
        that family, learner 0's distributions are re-scalarised (``"rescalarised"``).
        """
        if self.conditioning is not None:
            if learner not in (None, 0):
                raise ValueError(f"learner: a conditioned agent has one learner, 0; got {learner}")
            if utility is None:
                return 0, self.utilities[0], "conditioned"
            u = make_utility(utility, self.task.n_objectives)
            if self.conditioning.outside(u) is None:
                return 0, u, "conditioned"
            return 0, u, "nearest-conditioned" if u.name in self.conditioning.families else "rescalarised"
        if learner is not None:
            if not (0 <= learner < self.n_learners):
                raise ValueError(f"learner: must be in 0..{self.n_learners - 1}, got {learner}")
            u = self.utilities[learner] if utility is None else make_utility(utility, self.task.n_objectives)
            return learner, u, "learner" if u == self.utilities[learner] else "rescalarised"
        if utility is None:
            return 0, self.utilities[0], "learner"
        u = make_utility(utility, self.task.n_objectives)
        for i, lu in enumerate(self.utilities):
            if lu == u:
                return i, u, "learner"
        same = [i for i, lu in enumerate(self.utilities) if lu.name == u.name]
        if same:
            best = min(same, key=lambda i: _param_distance(self.utilities[i], u))
            return best, u, "nearest-learner"
        return 0, u, "rescalarised"

    def theta_for(self, utility=None) -> np.ndarray | None:
        """A conditioned agent's ``theta [dim]`` for ``utility`` (its own parameters inside the ranges, else the
        nearest point of the ranges; the centre for None or another family); None for an unconditioned agent."""
        if self.conditioning is None:
            return None
        return self.conditioning.center() if utility is None else self.conditioning.nearest(utility)

    def caveat(self, utility=None) -> str | None:
        """Why ``utility`` is not answered by a policy learned for it, or None when it is."""
        if utility is None:
            return None
        if self.conditioning is not None:
            reason = self.conditioning.outside(utility)
            if reason is None:
                return None
            return (f"{reason}: answered by the policy conditioned on the nearest trained parameters, "
                    f"{self.conditioning.utility_of(self.conditioning.nearest(utility)).spec}, re-scored by this utility")
        return None

    def atom_utilities(self, accrued: torch.Tensor, t: torch.Tensor, theta=None) -> torch.Tensor:
        """Every learner's utility of every episode return ``G_acc + gamma^t z``: ``[M, B, K]``; for a
        conditioned agent with ``theta [B, dim]``, each sample's own ``u_theta`` (``[1, B, K]``)."""
        if theta is not None and self.conditioning is not None:
            return self.conditioning.evaluate(translated_atoms(self.atoms, accrued, t, self.gamma), theta)[None]
        return atom_utilities(self.utility_stack, self.atoms, accrued, t, self.gamma)

    # ---------------------------------------------------------------- inference
    def features(self, obs: np.ndarray, accrued: np.ndarray, t: np.ndarray, theta=None) -> torch.Tensor:
        """Network input ``[B, n_features + d + n_time (+ dim theta)]``: observation encoding, accrued return,
        time and, for a conditioned agent, the utility's parameters ``theta [B, dim]`` (default: the ranges'
        centre) scaled to [-1, 1] by their ranges.

        Time enters as ``t / horizon``, or with ``time_features="onehot"`` one-hot over
        ``0..horizon``, or with ``"thermometer"`` as ``[t >= 1, ..., t >= horizon]``:
        ESR-optimal actions can switch sharply with t (a deadline), which a single scalar
        input learns slowly from the few early visits of a state. One-hot keeps every time
        apart; thermometer codes neighbouring times by inputs that differ in one place, so
        what holds at the often-visited times carries over to the rare ones.
        """
        enc = torch.as_tensor(self.task.encode_batch(np.asarray(obs)), dtype=torch.float32)
        acc = torch.as_tensor(np.asarray(accrued, dtype=np.float32)) / self.return_scale
        t_np = np.asarray(t)
        if self.config.time_features == "thermometer":
            steps = torch.arange(1, self.task.horizon + 1)
            tt = (torch.as_tensor(t_np)[:, None] >= steps[None, :]).to(torch.float32)
        elif self.n_time_features == 1:
            tt = torch.as_tensor(t_np.astype(np.float32))[:, None] / float(self.task.horizon)
        else:
            tt = torch.zeros(len(t_np), self.n_time_features)
            tt[torch.arange(len(t_np)), torch.as_tensor(np.minimum(t_np, self.task.horizon), dtype=torch.long)] = 1.0
        if self.conditioning is None:
            return torch.cat([enc, acc, tt], dim=1)
        if theta is None:
            theta = self.conditioning.center()[None]
        theta = np.broadcast_to(np.asarray(theta, dtype=np.float64).reshape(-1, self.conditioning.dim),
                                (len(t_np), self.conditioning.dim))
        return torch.cat([enc, acc, tt, torch.from_numpy(self.conditioning.inputs(theta))], dim=1)

    def probs(self, x: torch.Tensor, learner: int | None = None) -> torch.Tensor:
        """Distributions ``[M, B, A, K]`` (or ``[B, A, K]`` for one learner); a particle agent's points binned on
        the support's grid."""
        if self.particle_based:
            z = self.points(x, learner)
            return torch.as_tensor(particles_.binned(z.detach().numpy(), self.support), dtype=torch.float32)
        return torch.softmax(self.network(x, learner), dim=-1)

    def points(self, x: torch.Tensor, learner: int | None = None, network=None) -> torch.Tensor:
        """A particle agent's future-return points ``[M, B, A, N, d]`` (or ``[B, A, N, d]`` for one learner)."""
        if not self.particle_based:
            raise ValueError("representation: a categorical agent has atoms and probabilities, not particles")
        net = self.network if network is None else network
        return particles_.points(net(x, learner), self.n_particles, self.return_scale)

    def legal(self, obs) -> torch.Tensor:
        """``[B, A]`` bool: the task's legal actions at a batch of observations."""
        return torch.as_tensor(self.task.legal_actions(np.asarray(obs)))

    def scores(self, obs, accrued, t, utilities: Sequence[Utility] | None = None,
               learner: int | None = None, theta=None) -> torch.Tensor:
        """Expected utility ``[M, B, A]`` of every learner's actions at a batch of decision points
        (``-inf`` for illegal actions); with ``learner``, that learner's only, ``[B, A]``.

        A conditioned agent answers ``utilities=[u]`` with the policy conditioned on u's parameters
        (:meth:`theta_for`), and ``theta [B, dim]`` with each row's own ``u_theta``."""
        obs = np.asarray(obs)
        accrued_t = torch.as_tensor(np.asarray(accrued, dtype=np.float32))
        t_t = torch.as_tensor(np.asarray(t))
        with torch.no_grad():
            per_row = theta is not None and self.conditioning is not None and not utilities
            if self.conditioning is not None and theta is None:
                theta = self.theta_for(utilities[0] if utilities else None)
            x = self.features(obs, accrued_t.numpy(), t_t.numpy(), theta)
            if self.particle_based:
                z = self.points(x, learner)
                z = z if learner is None else z[None]
                if per_row:
                    q = particles_.scores(z, accrued_t, t_t, self.gamma, conditioning=self.conditioning,
                                          theta=np.asarray(theta).reshape(len(obs), -1))
                else:
                    stack = utilities or (self.utility_stack if learner is None else self._learner_stacks[learner])
                    q = particles_.scores(z, accrued_t, t_t, self.gamma, stack)
                if learner is not None:
                    q = q[0]
                return mask_illegal(q, self.legal(obs))
            p = self.probs(x, learner)
            if per_row:
                u = self.atom_utilities(accrued_t, t_t, np.asarray(theta).reshape(len(obs), -1)).to(p.dtype)
            else:
                stack = utilities or (self.utility_stack if learner is None else self._learner_stacks[learner])
                u = atom_utilities(stack, self.atoms, accrued_t, t_t, self.gamma).to(p.dtype)   # [M, B, K]
            q = expectation(p if learner is None else p[None], u)
            if learner is not None:
                q = q[0]
            return mask_illegal(q, self.legal(obs))

    def return_distribution(self, obs, accrued=None, t: int = 0, utility=None, learner: int | None = None) -> ReturnDistribution:
        """The learned distribution of every action at one decision point, scored by ``utility``."""
        d = self.task.n_objectives
        acc = np.zeros(d, dtype=np.float32) if accrued is None else np.asarray(accrued, dtype=np.float32).reshape(-1)
        if acc.shape != (d,):
            raise ValueError(f"accrued: needs {d} values (one per objective), got {acc.size}")
        if not np.all(np.isfinite(acc)):
            raise ValueError("accrued: values must be finite")
        if isinstance(t, bool) or int(t) != t or t < 0:
            raise ValueError(f"t: must be a whole number >= 0, got {t!r}")
        t = int(t)
        idx, u, how = self.resolve(utility, learner)
        obs_b = np.asarray(obs)[None]
        with torch.no_grad():
            asked = u if utility is not None else None
            theta = self.theta_for(asked)                       # None for an unconditioned agent
            x = self.features(obs_b, acc[None], np.array([t]), theta)
            pts = None
            if self.particle_based:
                z = self.points(x, learner=idx)[0]                                                  # [A, N, d]
                q = particles_.scores(z[None, None], torch.as_tensor(acc)[None], torch.tensor([t]), self.gamma,
                                      [u])[0, 0]                                                    # [A]
                pts = z.double().numpy()
                expected = pts.mean(1)                                                              # [A, d]
                probs = particles_.binned(pts, self.support)
            else:
                p = self.probs(x, learner=idx)[0]                                                   # [A, K]
                ret = translated_atoms(self.atoms, torch.as_tensor(acc)[None], torch.tensor([t]), self.gamma)
                q = expected_utilities(p[None, None], ret, [u])[0, 0]                              # [A]
                probs = p.double().numpy()
                expected = probs @ self.support.atoms                                              # [A, d]
        q_np = q.double().numpy()
        legal = self.legal(obs_b)[0].numpy()
        greedy = int(greedy_actions(mask_illegal(q, torch.as_tensor(legal))))
        return ReturnDistribution(
            probs=probs, atoms=self.support.atoms, expected_return=expected,
            expected_utility=q_np, particles=pts,
            greedy_action=None if greedy == UNDEFINED_ACTION else greedy, learner=idx,
            learner_utility=self.utilities[idx] if self.conditioning is None else
            self.conditioning.utility_of(theta), utility=u,
            answered_by=how, accrued=acc.astype(np.float64), t=t, legal=legal, support=self.support,
            objective_names=tuple(self.task.objective_names), action_names=tuple(self.task.action_names),
            caveat=self.caveat(asked))

    def act(self, obs, accrued=None, t: int = 0, greedy: bool = True, utility=None, learner: int | None = None,
            rng: np.random.Generator | None = None) -> int:
        """ESR-greedy (or softmax, temperature from the config) action for one decision point."""
        dist = self.return_distribution(obs, accrued, t, utility=utility, learner=learner)
        if greedy:
            if dist.greedy_action is None:
                raise UndefinedGreedyAction(f"utility: {dist.utility.spec} has no finite expected utility for any legal "
                                            f"action here (t = {t}); the greedy action is undefined")
            return dist.greedy_action
        rng = rng or np.random.default_rng()
        q = mask_illegal(torch.as_tensor(dist.expected_utility), torch.as_tensor(dist.legal))
        pi = softmax_policy(q, self.config.temperature, 0.0).numpy()
        return int(rng.choice(len(pi), p=pi / pi.sum()))

    def describe(self) -> dict:
        return {
            "algorithm": self.algorithm,
            "task": self.task.to_json(),
            "objective_names": list(self.task.objective_names),
            "action_names": list(self.task.action_names),
            "learners": [lr.to_json() for lr in self.learners],
            "support": self.support.to_json(),
            "config": self.config.to_json(),
            "steps": self.steps,
            "seed": self.seed,
            "conditioning": None if self.conditioning is None else self.conditioning.to_json(),
            "representation": self.config.representation,
        }


def _param_distance(a: Utility, b: Utility) -> float:
    """Euclidean distance between two utilities' numeric parameters (same family)."""
    total = 0.0
    for key in set(a.params) | set(b.params):
        x, y = a.params.get(key), b.params.get(key)
        xs = np.atleast_1d(np.asarray(x, dtype=float)) if _numeric(x) else None
        ys = np.atleast_1d(np.asarray(y, dtype=float)) if _numeric(y) else None
        if xs is None or ys is None or xs.shape != ys.shape:
            if x != y:
                total += 1e6  # a structural difference (e.g. another expression) is far
            continue
        total += float(np.sum((xs - ys) ** 2))
    return math.sqrt(total)


def _numeric(x) -> bool:
    if x is None or isinstance(x, (str, bool)):
        return False
    try:
        np.asarray(x, dtype=float)
        return True
    except (TypeError, ValueError):
        return False
