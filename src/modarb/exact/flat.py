"""A flat baseline: tabular Q-learning on the full state of one small fixed map.

The learner sees the state of :mod:`modarb.exact.mdp` -- (agent cell, predator cell, prizes
left), no step count -- and plays the real game: every step is
:func:`modarb.domain.rules.step`, the predator drawing from stream ``STREAM_WORLD`` of the
learning seed and the learner's exploration from stream ``STREAM_TRAIN`` of it, one
generator each, continued across episodes (as ``env.reset()`` without a seed continues).

Algorithm (Watkins' one-step Q-learning, Sutton & Barto section 6.5): Q starts at 0;
epsilon-greedy behaviour with a constant ``epsilon`` (greedy ties uniform, by
:func:`~modarb.domain.rng.argmax_random_tie`); update
``Q[s, a] += alpha * (r + gamma * max Q[s'] - Q[s, a])``, where a capture or success ends the
episode (no bootstrap) and a truncation at ``max_steps`` does bootstrap (the step count is not
part of the state, so the cut is not a property of ``s'``). After every episode the map is
reset to the layout's start. The learning curve is the exact value (:func:`mdp.evaluate`) of
the greedy policy of Q at checkpoints, counted in environment steps.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numba import njit

from modarb.domain.config import WorldConfig, check_int, check_probability
from modarb.domain.layout import Map
from modarb.domain.rng import (
    STREAM_TRAIN,
    STREAM_WORLD,
    argmax_random_tie,
    check_seed,
    new_rng,
    randint,
    uniform,
)
from modarb.domain.rules import (
    AC,
    AR,
    F_CAPTURED,
    F_COLLECTED,
    F_DONE,
    F_SUCCESS,
    N_ACTIONS,
    N_PREDATOR_ACTIONS,
    Params,
    StartMap,
    start_trial,
    step,
)
from modarb.exact import mdp


@dataclass(frozen=True)
class QLearningConfig:
    """Options of the flat tabular Q-learner (none comes from the thesis)."""

    steps: int = 200_000
    """Environment steps of learning per map (the budget)."""
    epsilon: float = 0.1
    """Exploration probability of the epsilon-greedy behaviour, constant."""
    alpha: float = 0.1
    """Step size, constant."""
    gamma: float = 0.99
    """Discount of the learner's targets (< 1 so that values stay bounded without a step
    count in the state); the greedy policy is then judged on the task's own objective."""
    checkpoints: int = 24
    """Evaluations of the greedy policy, at log-spaced step counts up to ``steps``."""
    seed: int = 0
    """Seed of the learner's streams (predator: STREAM_WORLD, exploration: STREAM_TRAIN)."""

    def __post_init__(self) -> None:
        check_int(self.steps, "steps", 1)
        check_int(self.checkpoints, "checkpoints", 1)
        check_probability(self.epsilon, "epsilon")
        check_probability(self.alpha, "alpha")
        check_probability(self.gamma, "gamma")
        check_seed(self.seed)
        for name in ("epsilon", "alpha", "gamma"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def checkpoint_steps(self) -> np.ndarray:
        """``int64[k]``: distinct step counts, log-spaced from 100 (or ``steps``) to ``steps``."""
        lo = min(100, self.steps)
        pts = np.geomspace(lo, self.steps, self.checkpoints).round().astype(np.int64)
        return np.unique(np.append(pts, self.steps))


@njit(cache=True)
def _learn(
    q: np.ndarray,
    n_steps: int,
    state: np.ndarray,
    prize: np.ndarray,
    mask: np.ndarray,
    start: StartMap,
    start_mask: int,
    cell_prize: np.ndarray,
    params: Params,
    epsilon: float,
    alpha: float,
    gamma: float,
    wrng: np.ndarray,
    arng: np.ndarray,
    episodes: np.ndarray,
) -> None:
    """``n_steps`` steps of Q-learning, continuing the episode held in ``state``/``prize``/
    ``mask`` (``mask[0]``: the prizes-left bits); every episode starts on the fixed map
    ``start``; ``episodes[0]`` counts finished episodes."""
    m = prize.shape[0]
    obstacle = start.obstacle
    comp = np.zeros(3)
    scratch = np.zeros(N_PREDATOR_ACTIONS)
    for _ in range(n_steps):
        s = mdp.trial_state_id(mask[0], state, m)
        if uniform(arng) < epsilon:
            a = randint(arng, N_ACTIONS)
        else:
            a = argmax_random_tie(q[s], arng)
        flags = step(state, prize, obstacle, a, params, wrng, comp, scratch)
        r = comp[0] + comp[1] + comp[2]
        if flags & F_COLLECTED:
            mask[0] &= ~(1 << cell_prize[state[AR] * m + state[AC]])
        if flags & (F_CAPTURED | F_SUCCESS):
            target = r
        else:
            s2 = mdp.trial_state_id(mask[0], state, m)
            best = q[s2, 0]
            for b in range(1, N_ACTIONS):
                if q[s2, b] > best:
                    best = q[s2, b]
            target = r + gamma * best
        q[s, a] += alpha * (target - q[s, a])
        if flags & F_DONE:
            episodes[0] += 1
            start_trial(start, m, 0.0, 0.0, 0, wrng, state, prize, obstacle)
            mask[0] = start_mask


@dataclass(frozen=True)
class LearningCurve:
    """Exact values of Q-learning's greedy policy at each checkpoint (``[k]`` arrays)."""

    steps: np.ndarray  # int64: environment steps of learning so far
    episodes: np.ndarray  # int64: episodes finished so far
    value: np.ndarray  # float64: objective value of the greedy policy from the start state
    success: np.ndarray  # float64: its exact success probability
    cum_reward: np.ndarray  # float64: its exact expected cum_reward
    q: np.ndarray  # float64[S, 4]: the final Q table


def q_learning(
    model: mdp.Model,
    layout: Map,
    config: QLearningConfig,
    world: WorldConfig,
    gamma: float = 1.0,
) -> LearningCurve:
    """Learn ``layout`` (whose exact model is ``model``) by Q-learning; return its curve.

    ``world`` gives ``max_steps`` (the episode cap and the evaluation horizon) and the
    rewards; ``gamma`` is the task objective's discount used to judge the greedy policy.
    """
    if not isinstance(config, QLearningConfig):
        raise ValueError(f"config must be a QLearningConfig, got {type(config).__name__}")
    if layout.size != model.size or world.size != model.size:
        raise ValueError("layout, model and world must have the same size")
    gamma = check_probability(gamma, "gamma")
    m = model.size
    start_state, start_prize, obstacle = layout.arrays()
    if model.index(start_state, start_prize) != model.start:
        raise ValueError("layout is not the map of this model")
    cell_prize = np.full(m * m, -1, dtype=np.int64)
    cell_prize[model.prize_cells] = np.arange(model.n_prizes)
    start_mask = (1 << model.n_prizes) - 1
    state, prize = start_state.copy(), start_prize.copy()
    mask = np.array([start_mask], dtype=np.int64)
    q = np.zeros((model.n_states, N_ACTIONS))
    wrng = new_rng(config.seed, STREAM_WORLD)
    arng = new_rng(config.seed, STREAM_TRAIN)
    episodes = np.zeros(1, dtype=np.int64)
    marks = config.checkpoint_steps()
    rows: list[tuple[int, int, float, float, float]] = []
    done = 0
    for mark in marks:
        _learn(
            q,
            int(mark - done),
            state,
            prize,
            mask,
            StartMap(True, start_state, start_prize, obstacle),
            start_mask,
            cell_prize,
            world.params(model.p_chase),
            config.epsilon,
            config.alpha,
            config.gamma,
            wrng,
            arng,
            episodes,
        )
        done = int(mark)
        values = mdp.evaluate(model, mdp.greedy_policy(q), world.max_steps, gamma)
        rows.append((done, int(episodes[0]), *values.at(model.start)))
    cols = list(zip(*rows, strict=True))
    return LearningCurve(
        steps=np.array(cols[0], dtype=np.int64),
        episodes=np.array(cols[1], dtype=np.int64),
        value=np.array(cols[2]),
        success=np.array(cols[3]),
        cum_reward=np.array(cols[4]),
        q=q,
    )


def fraction_closed(value: np.ndarray, random_value: float, optimum: float) -> np.ndarray:
    """Share of the gap from the uniform random policy's value to the optimum's that
    ``value`` closes: 0 at the random agent, 1 at the optimum (``nan`` when the two
    coincide, where the share means nothing). Returns can be negative, so a plain ratio to
    the optimum would not do."""
    span = optimum - random_value
    v = np.asarray(value, dtype=np.float64)
    if not span > 1e-9 * max(1.0, abs(optimum)):
        return np.full(v.shape, np.nan)
    return (v - random_value) / span


def steps_to_reach(steps: np.ndarray, fraction: np.ndarray, target: float) -> float:
    """The first checkpoint's step count at which ``fraction >= target`` (``nan``: never)."""
    hit = np.flatnonzero(np.asarray(fraction) >= target)
    return float(steps[hit[0]]) if hit.size else float("nan")
