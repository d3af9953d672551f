"""A modular agent for the Gymnasium env: one module instance per object, one arbitrator."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from modarb.arbitration import get_arbitrator
from modarb.arbitration.explain import marked
from modarb.arbitration.rules import VISION_PLANES, AgentRules, agent_rules
from modarb.domain.rng import MAX_SEED, STREAM_AGENT, new_rng
from modarb.domain.rules import ACTION_NAMES
from modarb.modules.artifact import ModuleSet, check_class_weights
from modarb.modules.relstate import index_lut, offset_row

PLANE_INDEX = {"prize": 2, "obstacle": 3, "predator": 1}
INSTANCE_ORDER = VISION_PLANES
"""Canonical order of instances: obstacles, predators, prizes; row-major within a plane."""
ORIGINAL_ORDER = ("prize", "obstacle", "predator")
"""The original experiment's order of instances (its selection's 'last' tie rule)."""


@dataclass(frozen=True)
class InstanceAdvice:
    """What one module instance argued at one decision."""

    cls: str
    position: tuple[int, int]
    offset: tuple[int, int]
    q: np.ndarray
    weight: float
    greedy: tuple[int, ...]
    vote: int | None
    """The action this instance pressed for at this decision (its vote, or the winner's
    choice under selection); ``None`` when it cast none."""


@dataclass(frozen=True)
class Explanation:
    """A per-decision trace: every instance's advice, the totals and the chosen action."""

    arbitrator: str
    tau: float
    agent: tuple[int, int]
    instances: tuple[InstanceAdvice, ...]
    totals: np.ndarray
    totals_label: str
    action: int
    reason: str
    decider: int | None = None
    """Index in :attr:`instances` of the instance that decided alone (the winner under
    selection, top-q and w-learning, the final leader under negotiated-w), the one
    :attr:`reason` names; ``None`` when all instances decide together (combination,
    greatest-mass, voting) or none is in sight."""

    def format(self) -> str:
        """Human-readable table of the trace."""
        names = ACTION_NAMES
        lines = [
            f"decision at agent {self.agent} by {self.arbitrator} (tau={self.tau:g})",
            f"  {'class':<10} {'pos':>8} {'offset':>9} "
            + " ".join(f"{n:>8}" for n in names)
            + f" {'weight':>8}  {'vote':<6} greedy",
        ]
        for inst in self.instances:
            greedy = "/".join(names[a] for a in inst.greedy)
            vote = names[inst.vote] if inst.vote is not None else "-"
            lines.append(
                f"  {inst.cls:<10} {inst.position!s:>8} {inst.offset!s:>9} "
                + " ".join(f"{v:8.2f}" for v in inst.q)
                + f" {inst.weight:8.2f}  "
                + f"{vote:<6} {greedy}"
            )
        lines.append(f"  {self.totals_label:<29} " + " ".join(f"{v:8.2f}" for v in self.totals))
        lines.append(f"  -> {names[self.action]}: {self.reason}")
        return "\n".join(lines)

    def __str__(self) -> str:
        """The table of :meth:`format`, so that ``print(agent.explain(obs))`` shows it."""
        return self.format()


class ModularAgent:
    """Acts in ``modarb/PredatorPrize-v0`` from its observation with trained modules.

    Every object on a class's observation plane is an instance of that class; its state is
    its position minus the agent's. ``arbitrator`` names one of
    :data:`modarb.arbitration.ARBITRATORS`; ``tau`` is its temperature (``None``: the
    arbitrator's default; 0 = greedy). The agent's random draws come from stream
    ``STREAM_AGENT`` of ``seed``: with ``env.reset(seed=s)`` and ``ModularAgent(..., seed=s)``
    the episode is exactly the rollout engine's trial ``s``.

    ``class_weights`` (``{"prize": 1, "obstacle": 2, "predator": 0.5}``) multiplies each
    class's Q values before the arbitrator reads them (:meth:`ModuleSet.weighted`): Module
    Combination then draws from ``softmax(sum_i w_class(i) * Q_class(i)(s_i, a) / tau)``, the
    modular model whose weights ``modarb irl`` fits. The explanation's Q rows are the
    weighted ones.

    Example
        >>> import gymnasium as gym, modarb
        >>> modules = modarb.train_modules(size=5, episodes=2)
        >>> agent = modarb.ModularAgent(modules, arbitrator="voting", seed=0)
        >>> env = gym.make("modarb/PredatorPrize-v0", size=5)
        >>> obs, _ = env.reset(seed=0)
        >>> agent.act(obs) in range(4)
        True
    """

    def __init__(
        self,
        modules: ModuleSet,
        arbitrator: str = "combination",
        seed: int | None = None,
        tau: float | None = None,
        size_policy: str = "clip",
        rules: object = "standard",
        class_weights: Mapping[str, float] | None = None,
    ) -> None:
        if not isinstance(modules, ModuleSet):
            raise ValueError(
                f"modules must be a ModuleSet (from train_modules or load_modules), "
                f"got {type(modules).__name__}"
            )
        self.class_weights = check_class_weights(class_weights, modules.names)
        """Each class's weight on its Q values (:meth:`ModuleSet.weighted`; empty: all 1)."""
        modules = modules.weighted(self.class_weights)
        self.modules = modules
        self.arbitrator = get_arbitrator(arbitrator)
        self.rules: AgentRules = agent_rules(rules, "rules")
        self._ap = self.rules.params()
        if tau is None:
            tau = self.rules.default_tau(self.arbitrator.name)
        self.tau = self.arbitrator.tau(tau)
        self.size_policy = size_policy
        index_lut(modules.size, modules.size, size_policy)  # validates the policy
        # The per-state strength the arbitrator reads (std of Q, max Q or learned W).
        self._w = {n: self.arbitrator.weights(modules, n) for n in modules.names}
        self._luts: dict[int, np.ndarray] = {}
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Restart the agent's generator from ``seed`` (``None``: a fresh random seed)."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, MAX_SEED))
        self.seed = seed
        self._rng = new_rng(seed, STREAM_AGENT)

    def _lut(self, m: int) -> np.ndarray:
        if m not in self._luts:
            self._luts[m] = index_lut(m, self.modules.size, self.size_policy)
        return self._luts[m]

    def _instances(self, obs: np.ndarray):
        obs = np.asarray(obs)
        if obs.ndim != 3 or obs.shape[0] != 4 or obs.shape[1] != obs.shape[2]:
            raise ValueError(f"obs must have shape (4, m, m), got {obs.shape}")
        m = obs.shape[1]
        agent = np.argwhere(obs[0])
        if len(agent) != 1:
            raise ValueError("obs must hold exactly one agent in plane 0")
        ar, ac = (int(v) for v in agent[0])
        lut = self._lut(m)
        meta, qs, ws, rank = [], [], [], []
        for k, plane in enumerate(INSTANCE_ORDER):
            cells = np.argwhere(obs[PLANE_INDEX[plane]])
            for cls in self.modules.on_plane(plane):
                table, weight = self.modules.tables[cls.name], self._w[cls.name]
                v = self.rules.vision[k] if self.rules.vision is not None else cls.vision
                for r, c in cells:
                    dr, dc = int(r) - ar, int(c) - ac
                    if v is not None and (abs(dr) > v or abs(dc) > v):
                        continue  # beyond the class's vision: no instance
                    row = offset_row.py_func(lut, dr, dc)
                    meta.append((cls.name, (int(r), int(c)), (dr, dc)))
                    qs.append(table[row])
                    ws.append(weight[row])
                    rank.append((ORIGINAL_ORDER.index(plane), len(rank)))
        q = np.array(qs, dtype=np.float64).reshape(-1, 4)
        w = np.array(ws, dtype=np.float64)
        # order[i]: instance i's rank in the original order (prizes, obstacles, predator).
        order = np.empty(len(rank), dtype=np.int64)
        order[sorted(range(len(rank)), key=rank.__getitem__)] = np.arange(len(rank))
        return (ar, ac), meta, q, w, order

    def act(self, obs: np.ndarray) -> int:
        """The action for observation ``obs`` (advances the agent's generator)."""
        _, _, q, w, order = self._instances(obs)
        trace = np.empty(len(w) + 4)
        arb = self.arbitrator
        return int(arb.choose(q, w, len(w), self.tau, self._rng, trace, self._ap, order))

    def explain(self, obs: np.ndarray) -> Explanation:
        """The trace of the decision :meth:`act` would make now (the generator is not
        advanced: the next ``act(obs)`` returns ``explanation.action``)."""
        agent, meta, q, w, order = self._instances(obs)
        n = len(w)
        trace = np.empty(n + 4)
        arb = self.arbitrator
        action = int(arb.choose(q, w, n, self.tau, self._rng.copy(), trace, self._ap, order))
        advice = []
        for i, ((cls, pos, off), qrow, weight) in enumerate(zip(meta, q, w, strict=True)):
            greedy = tuple(int(a) for a in np.flatnonzero(qrow == qrow.max()))
            vote = int(trace[i]) if trace[i] >= 0 else None
            advice.append(InstanceAdvice(cls, pos, off, qrow.copy(), float(weight), greedy, vote))
        totals = trace[n:].copy()
        mode = "greedy" if self.tau == 0 else f"softmax with tau {self.tau:g}"
        label, reason = arb.explain(advice, w, trace, action, mode)
        decider = marked(trace, n) if arb.single_decider else None
        return Explanation(
            arb.name, self.tau, agent, tuple(advice), totals, label, action, reason, decider
        )
