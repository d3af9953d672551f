"""SARSA(lambda) training of module classes (thesis Chapter 3, 2.2, Algorithm 1).

Every (agent cell, object cell) placement of the m x m training world is trained, with
epsilon-greedy exploration and replacing eligibility traces; epsilon and the learning rate
alpha anneal linearly from 1 towards 0 (equations 9 and 10). The training world holds the
agent and one object of the class (Figure 3) and uses the grid world's own rules: the
agent's and a chasing object's moves (:func:`modarb.domain.rules.move`,
:func:`~modarb.domain.rules.predator_action`) and the capture test
(:func:`~modarb.domain.rules.is_capture`).

Choices where the thesis is silent are options of :class:`TrainConfig`; docs/modules.md gives
the measurements behind the defaults.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numba import njit

from modarb.domain.config import check_int
from modarb.domain.rng import STREAM_TRAIN, argmax_random_tie, check_seed, new_rng, randint, uniform
from modarb.domain.rules import CAPTURE_SWAP, N_ACTIONS, is_capture, move, predator_action
from modarb.modules.classes import THESIS_CLASSES, ModuleClass
from modarb.modules.relstate import n_states, state_index

SCHEDULES = ("global", "per-placement")


@dataclass(frozen=True)
class TrainConfig:
    """Options of module training. The thesis fixes none of these but the size."""

    size: int = 9
    """Side m of the training world (thesis: 9, the size of the test world)."""
    episodes: int = 10
    """Episodes per (agent cell, object cell) placement (thesis: MAX_NUM_EPISODE, unstated)."""
    lam: float = 0.8
    """Trace decay lambda of SARSA(lambda) (unstated in the thesis)."""
    max_episode_steps: int = 40
    """Step cap of one training episode (thesis: MAX_NUM_STEP, unstated)."""
    schedule: str = "global"
    """Annealing counter of eqs. 9-10: 'global' counts every episode of the whole training,
    which runs in rounds of one episode per placement, in a fresh random order each round;
    'per-placement' follows Algorithm 1's loops literally and restarts at every placement."""
    seed: int = 0
    """Root seed; class k trains on stream STREAM_TRAIN of seed + k."""

    def __post_init__(self) -> None:
        check_int(self.size, "size", 2)
        check_int(self.episodes, "episodes", 1)
        check_int(self.max_episode_steps, "max_episode_steps", 1)
        if not isinstance(self.lam, int | float) or not 0.0 <= float(self.lam) <= 1.0:
            raise ValueError(f"lam (lambda) must be a number in [0, 1], got {self.lam!r}")
        object.__setattr__(self, "lam", float(self.lam))
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {self.schedule!r}")
        check_seed(self.seed)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@njit(cache=True, inline="always")
def _epsilon_greedy(q: np.ndarray, s: int, eps: float, rng: np.ndarray) -> int:
    if uniform(rng) < eps:
        return randint(rng, N_ACTIONS)
    return argmax_random_tie(q[s], rng)


@njit(cache=True)
def _episode(
    q: np.ndarray,
    trace: np.ndarray,
    trace_action: np.ndarray,
    visited: np.ndarray,
    in_list: np.ndarray,
    m: int,
    ar: int,
    ac: int,
    orow: int,
    ocol: int,
    reward: float,
    gamma: float,
    lam: float,
    capture: bool,
    terminal: bool,
    chase: bool,
    p_chase: float,
    max_steps: int,
    eps: float,
    alpha: float,
    rng: np.ndarray,
    scratch: np.ndarray,
) -> int:
    """One SARSA(lambda) episode with replacing traces; returns the steps taken."""
    s = state_index(orow - ar, ocol - ac, m)
    a = _epsilon_greedy(q, s, eps, rng)
    n_visited = 0
    decay = gamma * lam
    steps = 0
    while True:
        if chase:
            oa = predator_action(orow, ocol, ar, ac, m, p_chase, rng, scratch)
            nor, noc = move(orow, ocol, oa, m)
        else:
            nor, noc = orow, ocol
        nar, nac = move(ar, ac, a, m)
        if capture:
            contact = is_capture(ar, ac, nar, nac, orow, ocol, nor, noc, CAPTURE_SWAP)
        else:
            contact = nar == nor and nac == noc
        r = reward if contact else 0.0
        done = contact and terminal
        steps += 1
        s2 = state_index(nor - nar, noc - nac, m)
        if done:
            delta = r - q[s, a]
            a2 = 0
        else:
            a2 = _epsilon_greedy(q, s2, eps, rng)
            delta = r + gamma * q[s2, a2] - q[s, a]
        # Replacing trace: e(s, a) = 1, the other actions of s drop to 0.
        if not in_list[s]:
            in_list[s] = True
            visited[n_visited] = s
            n_visited += 1
        trace[s] = 1.0
        trace_action[s] = a
        step_size = alpha * delta
        for i in range(n_visited):
            v = visited[i]
            e = trace[v]
            if e != 0.0:
                q[v, trace_action[v]] += step_size * e
                trace[v] = e * decay
        if done or steps >= max_steps:
            break
        s = s2
        a = a2
        ar, ac, orow, ocol = nar, nac, nor, noc
    for i in range(n_visited):
        v = visited[i]
        trace[v] = 0.0
        in_list[v] = False
    return steps


@njit(cache=True)
def train_table(
    m: int,
    reward: float,
    gamma: float,
    lam: float,
    capture: bool,
    terminal: bool,
    chase: bool,
    p_chase: float,
    episodes: int,
    max_steps: int,
    global_schedule: bool,
    rng: np.ndarray,
    progress: np.ndarray,
) -> np.ndarray:
    """Train one module class; returns its Q table ``float64[(2m-1)**2, 4]``.

    Placements where agent and object share a cell are skipped when contact there ends the
    episode (a collected prize, a capture): such a start has no decision to learn.
    ``progress[0]`` counts finished episodes and ``progress[1]`` steps, for a progress bar.
    """
    ns = (2 * m - 1) * (2 * m - 1)
    q = np.zeros((ns, N_ACTIONS))
    trace = np.zeros(ns)
    trace_action = np.zeros(ns, dtype=np.int64)
    visited = np.zeros(ns, dtype=np.int64)
    in_list = np.zeros(ns, dtype=np.bool_)
    scratch = np.zeros(N_ACTIONS)
    cells = m * m
    placements = np.empty((cells * cells, 4), dtype=np.int64)
    n_place = 0
    for agent_cell in range(cells):
        for obj_cell in range(cells):
            if agent_cell == obj_cell and terminal:
                continue
            placements[n_place, 0] = agent_cell // m
            placements[n_place, 1] = agent_cell % m
            placements[n_place, 2] = obj_cell // m
            placements[n_place, 3] = obj_cell % m
            n_place += 1
    total = episodes * n_place
    order = np.arange(n_place)
    for k in range(total):
        if global_schedule:
            # Rounds of one episode per placement; a fresh random order of placements every
            # round, so no part of the grid is systematically trained last (with the smallest
            # learning rate). The counter of eqs. 9-10 runs over the whole training.
            pi = k % n_place
            if pi == 0:
                for i in range(n_place - 1, 0, -1):
                    j = randint(rng, i + 1)
                    order[i], order[j] = order[j], order[i]
            p = order[pi]
            frac = 1.0 - k / total
        else:
            # Algorithm 1's loops literally: every placement in turn, the counter restarting.
            p = k // episodes
            frac = 1.0 - (k % episodes) / episodes
        progress[1] += _episode(
            q,
            trace,
            trace_action,
            visited,
            in_list,
            m,
            placements[p, 0],
            placements[p, 1],
            placements[p, 2],
            placements[p, 3],
            reward,
            gamma,
            lam,
            capture,
            terminal,
            chase,
            p_chase,
            max_steps,
            frac,
            frac,
            rng,
            scratch,
        )
        progress[0] = k + 1
    return q


def train_class_counted(
    cls: ModuleClass, config: TrainConfig, class_index: int = 0
) -> tuple[np.ndarray, int, int]:
    """Train one module class under ``config``; returns ``(Q table, episodes, env steps)``.

    An env step is one move of the agent (and of a chasing object) in the class's
    two-object training world. Training is deterministic, so calling this again on a
    trained set's classes and config replays its training exactly (and counts its cost).
    """
    rng = new_rng(config.seed + class_index, STREAM_TRAIN)
    progress = np.zeros(2, dtype=np.int64)
    q = train_table(
        config.size,
        cls.reward,
        cls.gamma,
        config.lam,
        cls.contact == "capture",
        cls.terminal,
        cls.motion == "chase",
        cls.p_chase,
        config.episodes,
        config.max_episode_steps,
        config.schedule == "global",
        rng,
        progress,
    )
    return q, int(progress[0]), int(progress[1])


def train_class(cls: ModuleClass, config: TrainConfig, class_index: int = 0) -> np.ndarray:
    """Train one module class under ``config``; returns its Q table."""
    return train_class_counted(cls, config, class_index)[0]


def train_modules(
    classes: tuple[ModuleClass, ...] | list[ModuleClass] = THESIS_CLASSES,
    config: TrainConfig | None = None,
    on_class: Callable[[str, float], None] | None = None,
    **options: Any,
):
    """Train every class and return a :class:`~modarb.modules.artifact.ModuleSet`.

    ``options`` are :class:`TrainConfig` fields (``size``, ``episodes``, ``lam``,
    ``max_episode_steps``, ``schedule``, ``seed``) when no ``config`` is given.
    ``on_class(name, seconds)`` is called after each class, for progress display.
    """
    from modarb.modules.artifact import ModuleSet

    if config is None:
        config = TrainConfig(**options)
    elif options:
        raise ValueError("pass either config or TrainConfig options, not both")
    classes = tuple(classes)
    names = [c.name for c in classes]
    if len(set(names)) != len(names):
        raise ValueError(f"module class names must be unique, got {names}")
    tables = {}
    seconds = {}
    for k, cls in enumerate(classes):
        t0 = time.perf_counter()
        tables[cls.name] = train_class(cls, config, k)
        seconds[cls.name] = time.perf_counter() - t0
        if on_class is not None:
            on_class(cls.name, seconds[cls.name])
    assert all(t.shape == (n_states(config.size), N_ACTIONS) for t in tables.values())
    return ModuleSet(classes=classes, tables=tables, config=config, train_seconds=seconds)
