"""SARSA(lambda) training of module classes (thesis Chapter 3, 2.2, Algorithm 1).

Every (agent cell, object cell) placement of the m x m training world is trained, with
epsilon-greedy exploration and replacing eligibility traces; epsilon and the learning rate
alpha anneal linearly from 1 towards 0 (equations 9 and 10). The training world holds the
agent and one object of the class (Figure 3) and uses the grid world's own rules: the
agent's and the object's moves (:func:`modarb.domain.rules.move`,
:func:`~modarb.domain.rules.object_move`) and the contact test
(:func:`~modarb.domain.rules.meets`), the class's ``contact`` choosing capture or entering
and the config's rule set (:attr:`TrainConfig.rules`) the capture rule.

Choices where the thesis is silent are options of :class:`TrainConfig`; docs/modules.md gives
the measurements behind the defaults.

``TrainConfig(procedure="original")`` instead trains as the thesis's experiment was actually
trained (``reinforceM1.py`` to ``reinforceM3.py`` of the original code; docs/modules.md,
"The original training procedure"): each class on a ``(vision + 1)``-sided world, the agent
at its four corners, per-class episode counts, lambdas and schedules, traces that are never
cleared and the original's coin-flip tie rule. Both procedures run the same compiled episode.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from modarb.domain.rng import (
    STREAM_TRAIN,
    argmax_coin,
    argmax_random_tie,
    new_rng,
    randint,
    uniform,
)
from modarb.domain.rules import (
    N_ACTIONS,
    N_PREDATOR_ACTIONS,
    Params,
    meets,
    move,
    object_move,
)
from modarb.modules.artifact import ModuleSet
from modarb.modules.classes import PLANES, THESIS_CLASSES, ModuleClass
from modarb.modules.config import (
    ORIGINAL_MAX_STEPS,
    ORIGINAL_SCHEDULES,
    TrainConfig,
)
from modarb.modules.relstate import embed_table, n_states, state_index

_STANDARD = TrainConfig()


@njit(cache=True)
def _epsilon_greedy(q: np.ndarray, s: int, eps: float, coin_flip: bool, rng: np.ndarray) -> int:
    """A uniform action with probability ``eps``, else the greedy one (ties: uniform, or
    the original's coin-flip rule)."""
    if uniform(rng) < eps:
        return randint(rng, N_ACTIONS)
    if coin_flip:
        return argmax_coin(q[s], rng)
    return argmax_random_tie(q[s], rng)


@njit(cache=True)
def _episode(
    q: np.ndarray,
    trace: np.ndarray,
    trace_action: np.ndarray,
    visited: np.ndarray,
    in_list: np.ndarray,
    n_list: np.ndarray,
    m: int,
    ar: int,
    ac: int,
    orow: int,
    ocol: int,
    reward: float,
    gamma: float,
    lam: float,
    capture: bool,
    params: Params,
    terminal: bool,
    chase: bool,
    max_steps: int,
    eps: float,
    alpha: float,
    original: bool,
    rng: np.ndarray,
    scratch: np.ndarray,
) -> tuple[int, float, bool]:
    """One SARSA(lambda) episode; returns the steps taken, the reward summed over them
    (undiscounted) and whether contact with the object happened.

    ``visited[:n_list[0]]`` lists the states whose trace may be non-zero (``in_list`` marks
    them); a state leaves the list once its trace is 0. ``original=False``: replacing
    traces, cleared when the episode ends, ties uniform. ``original=True``, the original
    code (``reinforceM1.py``): the taken action's trace *adds* 1 (the state's other actions
    drop to 0), traces carry over into the next episode, ties by the coin-flip rule.

    The object moves first when it chases (the original's order; moves are decided from
    the positions before the step, so the order changes nothing under these rules).
    ``capture`` says whether contact is the capture test, taken under the world's capture
    rule ``params.capture`` (:func:`meets`); a chasing object moves at ``params.p_chase``
    (:func:`object_move`). ``params`` is :meth:`TrainConfig.params` of the class.
    """
    s = state_index(orow - ar, ocol - ac, m)
    a = _epsilon_greedy(q, s, eps, original, rng)
    n_visited = n_list[0]
    decay = gamma * lam
    steps = 0
    ret = 0.0
    touched = False
    while True:
        nor, noc = object_move(orow, ocol, ar, ac, chase, m, params, rng, scratch)
        nar, nac = move(ar, ac, a, m)
        contact = meets(capture, ar, ac, nar, nac, orow, ocol, nor, noc, params.capture)
        r = reward if contact else 0.0
        done = contact and terminal
        steps += 1
        ret += r
        touched = touched or contact
        s2 = state_index(nor - nar, noc - nac, m)
        if done:
            delta = r - q[s, a]
            a2 = 0
        else:
            a2 = _epsilon_greedy(q, s2, eps, original, rng)
            delta = r + gamma * q[s2, a2] - q[s, a]
        # The other actions of s drop to 0 (one trace per state, for trace_action[s]);
        # standard: e(s, a) = 1 (replacing); original: e(s, a) += 1.
        if not in_list[s]:
            in_list[s] = True
            visited[n_visited] = s
            n_visited += 1
        if original and trace_action[s] == a:
            trace[s] += 1.0
        else:
            trace[s] = 1.0
        trace_action[s] = a
        step_size = alpha * delta
        # Each state's entry is updated on its own, so dropping the states whose trace is 0
        # (keeping the others in order) changes no value.
        kept = 0
        for i in range(n_visited):
            v = visited[i]
            e = trace[v]
            if e != 0.0:
                q[v, trace_action[v]] += step_size * e
                trace[v] = e * decay
                visited[kept] = v
                kept += 1
            else:
                in_list[v] = False
        n_visited = kept
        if done or steps >= max_steps:
            break
        s = s2
        a = a2
        ar, ac, orow, ocol = nar, nac, nor, noc
    if not original:
        for i in range(n_visited):
            v = visited[i]
            trace[v] = 0.0
            in_list[v] = False
        n_visited = 0
    n_list[0] = n_visited
    return steps, ret, touched


def training_placements(m: int, terminal: bool, original: bool) -> np.ndarray:
    """``int64[n, 4]``: the (agent row, agent col, object row, object col) placements of a
    class's training, in training order.

    Standard: every agent cell times every object cell, row-major. Original
    (``reinforceM1.py``): the agent at the corners (m-1, m-1), (0, m-1), (m-1, 0), (0, 0) in
    that order, times every object cell, row-major. Either way a placement with agent and
    object on one cell is left out when contact ends the episode (``terminal``): the
    original's loop takes no step there.
    """
    cells = m * m
    out = np.empty((cells * cells, 4), dtype=np.int64)
    n = 0
    for agent_cell in range(4 if original else cells):
        if original:
            ar = m - 1 if agent_cell % 2 == 0 else 0
            ac = m - 1 if agent_cell < 2 else 0
        else:
            ar = agent_cell // m
            ac = agent_cell % m
        for obj_cell in range(cells):
            if ar == obj_cell // m and ac == obj_cell % m and terminal:
                continue
            out[n, 0] = ar
            out[n, 1] = ac
            out[n, 2] = obj_cell // m
            out[n, 3] = obj_cell % m
            n += 1
    return out[:n]


def original_rates(
    e: int, episodes: int, exploit_start: float, exploit_cap: float
) -> tuple[float, float]:
    """``(epsilon, alpha)`` of episode ``e`` of a placement in the original procedure:
    the original takes the greedy action with probability
    ``min(exploit_start + e * (1/episodes), exploit_cap)``, so modarb's epsilon (the chance
    of a uniform action) is one minus that; ``alpha = 1 - e * (1/episodes)``."""
    step = 1.0 / episodes
    return 1.0 - min(exploit_start + e * step, exploit_cap), 1.0 - e * step


@njit(cache=True)
def train_table(
    m: int,
    reward: float,
    gamma: float,
    lam: float,
    capture: bool,
    params: Params,
    terminal: bool,
    chase: bool,
    episodes: int,
    max_steps: int,
    global_schedule: bool,
    original: bool,
    placements: np.ndarray,
    rates: np.ndarray,
    rng: np.ndarray,
    progress: np.ndarray,
    curve: np.ndarray,
    q: np.ndarray,
    trace: np.ndarray,
    trace_action: np.ndarray,
    visited: np.ndarray,
    in_list: np.ndarray,
    n_list: np.ndarray,
    scratch: np.ndarray,
    order: np.ndarray,
    first: int,
    stop: int,
) -> None:
    """Train one module class into ``q`` (``float64[(2m-1)**2, 4]``, zeros): episodes
    ``first .. stop - 1`` of the ``episodes * len(placements)`` of the whole training.
    Every state the training carries from one episode to the next is in the arrays, so
    calls over consecutive ranges train exactly as one call over all (:func:`train_class_curve`
    makes them in chunks of about :data:`TRAIN_CHUNK_STEPS` steps, so Ctrl-C reaches it).

    ``placements`` (``int64[n, 4]``) are :func:`training_placements`' (those where contact
    on the start cell would end the episode are left out: such a start has no decision to
    learn). ``original=True`` is the original code's procedure (``reinforceM1.py``): the
    placements in turn, ``episodes`` in a row each, episode ``e`` of a placement at epsilon
    ``rates[e, 0]`` and alpha ``rates[e, 1]`` (:func:`original_rates`); ``global_schedule``
    is then unused. ``params`` (:meth:`TrainConfig.params` at the class's p_chase) gives the
    chasing object's p_chase and the world's capture rule, under which a class with contact
    'capture' meets its object.
    ``progress[0]`` counts finished episodes and ``progress[1]`` steps.

    ``curve`` (``float64[b, 4]``, zeros, ``b >= 1``) receives the learning curve in ``b``
    consecutive blocks of (nearly) equally many episodes: episode ``e`` counts in row
    ``e * b // total``, which sums its blocks' episodes, env steps, rewards and successes (a
    success is contact for a class with a positive reward, no contact for the others).
    Recording draws nothing: the tables do not depend on it.

    The work arrays come from the caller (:func:`_train_work`, so that the compiled code
    allocates nothing): ``trace`` (float64), ``trace_action``, ``visited`` (int64) and
    ``in_list`` (bool), one entry per state, zeros; ``n_list`` int64[1], zero; ``scratch``
    float64[N_PREDATOR_ACTIONS] (the object's move); ``order`` ``arange(len(placements))``.
    """
    n_place = placements.shape[0]
    total = episodes * n_place
    blocks = curve.shape[0]
    for k in range(first, stop):
        eps = alpha = 0.0
        if original:
            p = k // episodes
            eps = rates[k % episodes, 0]
            alpha = rates[k % episodes, 1]
        elif global_schedule:
            # Rounds of one episode per placement; a fresh random order of placements every
            # round, so no part of the grid is systematically trained last (with the smallest
            # learning rate). The counter of eqs. 9-10 runs over the whole training.
            pi = k % n_place
            if pi == 0:
                for i in range(n_place - 1, 0, -1):
                    j = randint(rng, i + 1)
                    order[i], order[j] = order[j], order[i]
            p = order[pi]
            eps = alpha = 1.0 - k / total
        else:
            # Algorithm 1's loops literally: every placement in turn, the counter restarting.
            p = k // episodes
            eps = alpha = 1.0 - (k % episodes) / episodes
        steps, ret, touched = _episode(
            q,
            trace,
            trace_action,
            visited,
            in_list,
            n_list,
            m,
            placements[p, 0],
            placements[p, 1],
            placements[p, 2],
            placements[p, 3],
            reward,
            gamma,
            lam,
            capture,
            params,
            terminal,
            chase,
            max_steps,
            eps,
            alpha,
            original,
            rng,
            scratch,
        )
        progress[1] += steps
        progress[0] = k + 1
        row = (k * blocks) // total
        curve[row, 0] += 1.0
        curve[row, 1] += steps
        curve[row, 2] += ret
        if touched == (reward > 0.0):
            curve[row, 3] += 1.0


def _train_work(m: int, n_place: int) -> tuple[np.ndarray, ...]:
    """:func:`train_table`'s ``q`` and work arrays for an ``m x m`` world and ``n_place``
    placements."""
    ns = (2 * m - 1) * (2 * m - 1)
    return (
        np.zeros((ns, N_ACTIONS)),
        np.zeros(ns),
        np.zeros(ns, dtype=np.int64),
        np.zeros(ns, dtype=np.int64),
        np.zeros(ns, dtype=np.bool_),
        np.zeros(1, dtype=np.int64),
        np.zeros(N_PREDATOR_ACTIONS),
        np.arange(n_place, dtype=np.int64),
    )


TRAIN_CHUNK_STEPS = 2_000_000
"""Most env steps of one call into the compiled trainer (at most a few tenths of a second):
training runs in chunks of ``TRAIN_CHUNK_STEPS // max_episode_steps`` episodes (at least
one), and between chunks Python sees Ctrl-C. The tables do not depend on it."""
CURVE_POINTS = 200
"""Points of a learning curve: of a class's training (:class:`TrainingCurve`) and of the
curves drawn from per-episode statistics (:mod:`modarb.analysis.curves`); fewer when there
are fewer episodes."""


@dataclass(frozen=True)
class TrainingCurve:
    """How one class's training went: its episodes in :data:`CURVE_POINTS` consecutive
    blocks, in training order. Each array has one entry per block."""

    episodes: np.ndarray
    """``int64``: episodes in the block."""
    env_steps: np.ndarray
    """``int64``: env steps of the block's episodes (moves of the agent in the class's
    two-object training world)."""
    cum_reward: np.ndarray
    """``float64``: mean undiscounted reward of the block's episodes."""
    success_rate: np.ndarray
    """``float64`` in [0, 1]: share of the block's episodes that succeeded: contact with
    the object for a class with a positive reward (a prize reached), none for the others
    (an obstacle or predator avoided)."""


def train_class_curve(
    cls: ModuleClass, config: TrainConfig, class_index: int = 0
) -> tuple[np.ndarray, TrainingCurve]:
    """Train one module class under ``config``; returns its Q table and learning curve.

    An env step is one move of the agent (and of a chasing object) in the class's
    two-object training world. Training is deterministic, so calling this again on a
    trained set's classes and config replays its training exactly (and counts its cost).
    Under procedure 'original' the class trains on a ``(vision + 1)``-sided world and its
    table is placed in the set's layout (:func:`~modarb.modules.relstate.embed_table`).
    """
    check_class(cls, config)
    rng = new_rng(config.seed + class_index, STREAM_TRAIN)
    progress = np.zeros(2, dtype=np.int64)
    original = config.procedure == "original"
    if original:
        assert cls.vision is not None
        sched = ORIGINAL_SCHEDULES[cls.plane]
        m, lam, max_steps = cls.vision + 1, sched.lam, ORIGINAL_MAX_STEPS
        episodes = config.original_episodes[PLANES.index(cls.plane)]
        exploit_start, exploit_cap = sched.exploit_start, sched.exploit_cap
    else:
        m, lam, max_steps = config.size, config.lam, config.max_episode_steps
        episodes = config.episodes
        exploit_start = exploit_cap = 0.0
    rates = np.array(
        [original_rates(e, episodes, exploit_start, exploit_cap) for e in range(episodes)]
        if original
        else np.zeros((0, 2))
    )
    placements = training_placements(m, cls.terminal, original)
    total = episodes * len(placements)
    curve = np.zeros((max(1, min(CURVE_POINTS, total)), 4))
    work = _train_work(m, len(placements))
    q = work[0]
    params = config.params(cls.p_chase)
    per = max(1, TRAIN_CHUNK_STEPS // max_steps)
    for first in range(0, total, per):  # back in Python between chunks: Ctrl-C gets here
        train_table(
            m,
            cls.reward,
            cls.gamma,
            lam,
            cls.contact == "capture",
            params,
            cls.terminal,
            cls.motion == "chase",
            episodes,
            max_steps,
            config.schedule == "global",
            original,
            placements,
            rates,
            rng,
            progress,
            curve,
            *work,
            first,
            min(total, first + per),
        )
    if original:
        assert cls.vision is not None
        q = embed_table(q, cls.vision, config.size)
    n = np.maximum(curve[:, 0], 1.0)
    return q, TrainingCurve(
        episodes=curve[:, 0].astype(np.int64),
        env_steps=curve[:, 1].astype(np.int64),
        cum_reward=curve[:, 2] / n,
        success_rate=curve[:, 3] / n,
    )


def train_class_counted(
    cls: ModuleClass, config: TrainConfig, class_index: int = 0
) -> tuple[np.ndarray, int, int]:
    """Train one module class under ``config``; returns ``(Q table, episodes, env steps)``
    (see :func:`train_class_curve`)."""
    q, curve = train_class_curve(cls, config, class_index)
    return q, int(curve.episodes.sum()), int(curve.env_steps.sum())


def check_class(cls: ModuleClass, config: TrainConfig) -> None:
    """Raise ``ValueError`` unless ``cls`` can be trained under ``config``."""
    if config.procedure != "original":
        return
    if cls.vision is None or cls.vision < 1:
        raise ValueError(
            f"vision of module class {cls.name!r} must be an integer >= 1 for procedure "
            f"'original', which trains a class on a (vision + 1)-sided world; got {cls.vision!r}"
        )
    if cls.vision > config.size - 1:
        raise ValueError(
            f"size must be at least {cls.vision + 1} to hold the table of module class "
            f"{cls.name!r} (vision {cls.vision}), got {config.size}"
        )


def train_class(cls: ModuleClass, config: TrainConfig, class_index: int = 0) -> np.ndarray:
    """Train one module class under ``config``; returns its Q table."""
    return train_class_counted(cls, config, class_index)[0]


def train_modules(
    classes: tuple[ModuleClass, ...] | list[ModuleClass] = THESIS_CLASSES,
    config: TrainConfig | None = None,
    on_class: Callable[[str, float], None] | None = None,
    **options: Any,
) -> ModuleSet:
    """Train every class and return a :class:`~modarb.modules.artifact.ModuleSet`.

    ``options`` are :class:`TrainConfig` fields (``size``, ``episodes``, ``lam``,
    ``max_episode_steps``, ``schedule``, ``seed``, ``procedure``, ``original_episodes``)
    when no ``config`` is given. For the original experiment's training:
    ``train_modules(ORIGINAL_CLASSES, TrainConfig.original(seed=0))``.
    ``on_class(name, seconds)`` is called after each class, for progress display.
    :func:`train_modules_curves` trains the same and also returns the learning curves.
    """
    return train_modules_curves(classes, config, on_class, **options)[0]


def train_modules_curves(
    classes: tuple[ModuleClass, ...] | list[ModuleClass] = THESIS_CLASSES,
    config: TrainConfig | None = None,
    on_class: Callable[[str, float], None] | None = None,
    **options: Any,
) -> tuple[ModuleSet, dict[str, TrainingCurve]]:
    """:func:`train_modules`, returning ``(module set, {class name: TrainingCurve})``."""
    if config is None:
        config = TrainConfig(**options)
    elif options:
        raise ValueError("pass either config or TrainConfig options, not both")
    classes = tuple(classes)
    names = [c.name for c in classes]
    if len(set(names)) != len(names):
        raise ValueError(f"module class names must be unique, got {names}")
    for cls in classes:
        check_class(cls, config)
    tables = {}
    seconds = {}
    curves = {}
    for k, cls in enumerate(classes):
        t0 = time.perf_counter()
        tables[cls.name], curves[cls.name] = train_class_curve(cls, config, k)
        seconds[cls.name] = time.perf_counter() - t0
        if on_class is not None:
            on_class(cls.name, seconds[cls.name])
    assert all(t.shape == (n_states(config.size), N_ACTIONS) for t in tables.values())
    modules = ModuleSet(classes=classes, tables=tables, config=config, train_seconds=seconds)
    return modules, curves
