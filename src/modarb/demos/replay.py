"""Episodes rebuilt from their seed and actions by the rules core, and files checked that way.

:func:`replay_actions` plays a list of actions from an episode's start (its seed's map and
predator draws, or its layout) through :func:`modarb.domain.rules.step`, the one copy of the
rules, and returns the :class:`~modarb.demos.format.DemoEpisode` they make: every recorder
that knows only the actions (the compiled engine) writes what this returns, and
:func:`verify` replays every episode of a file and compares it row by row.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

import pyarrow as pa

from modarb.demos.format import (
    DemoEpisode,
    Demos,
    DemosError,
    EpisodeSettings,
    decisions_table,
)
from modarb.domain.config import WorldConfig
from modarb.domain.layout import parse_layout
from modarb.domain.rng import STREAM_WORLD, stream_state
from modarb.domain.rules import (
    AC,
    AR,
    F_CAPTURED,
    F_DONE,
    F_SUCCESS,
    F_TRUNCATED,
    N_PREDATOR_ACTIONS,
    N_STATE,
    PC,
    PRIZES_LEFT,
    PR,
    Params,
    StartMap,
    random_start,
    start_trial,
    step,
    trial_params,
)


@njit(cache=True)
def _play_many(
    seeds, p_obstacle, p_chase, base: Params, p_prize, draw, m, start: StartMap, actions,
    starts, pos, reward, flags, p_at, p_cells, o_at, o_cells,
) -> int:  # fmt: skip
    """Many episodes in one loop: episode ``i`` plays ``actions[starts[i]:starts[i+1]]``
    from seed ``seeds[i]``'s map (or ``start``'s fixed map, :func:`start_trial`) and
    predator, writing ``pos``, ``reward``
    and ``flags`` per decision (flat over all decisions) and the cells of the prizes left and
    of the obstacles before each decision ``t`` into ``p_cells[p_at[t]:p_at[t + 1]]`` and
    ``o_cells[o_at[t]:o_at[t + 1]]``. Returns -1; or ``i >= 0``, the first episode that ends
    before its actions do; or ``-2 - i`` when the cell arrays are full at episode ``i``."""
    state = np.zeros(N_STATE, dtype=np.int64)
    prize = np.zeros((m, m), dtype=np.uint8)
    obstacle = np.zeros((m, m), dtype=np.uint8)
    rng = np.zeros(1, dtype=np.uint64)
    components = np.zeros(3)
    scratch = np.zeros(N_PREDATOR_ACTIONS)
    k = 0
    j = 0
    p_at[0] = 0
    o_at[0] = 0
    for i in range(len(seeds)):
        rng[0] = stream_state(seeds[i], STREAM_WORLD)
        start_trial(start, m, p_prize, p_obstacle[i], draw, rng, state, prize, obstacle)
        n_obs = 0
        for r in range(m):
            for c in range(m):
                n_obs += obstacle[r, c]
        params = trial_params(base, p_chase[i])
        last = starts[i + 1] - 1
        for t in range(starts[i], starts[i + 1]):
            if k + state[PRIZES_LEFT] > len(p_cells) or j + n_obs > len(o_cells):
                return -2 - i
            pos[t, 0] = state[AR]
            pos[t, 1] = state[AC]
            pos[t, 2] = state[PR]
            pos[t, 3] = state[PC]
            for r in range(m):
                for c in range(m):
                    if prize[r, c]:
                        p_cells[k] = r * m + c
                        k += 1
                    if obstacle[r, c]:
                        o_cells[j] = r * m + c
                        j += 1
            p_at[t + 1] = k
            o_at[t + 1] = j
            f = step(state, prize, obstacle, actions[t], params, rng, components, scratch)
            reward[t] = components[0] + components[1] + components[2]
            flags[t] = f
            if f & F_DONE and t < last:
                return i
    return -1


class _Played(NamedTuple):
    """Raw outputs of :func:`_play_many` over ``n`` decisions (see there)."""

    pos: np.ndarray
    reward: np.ndarray
    flags: np.ndarray
    prize_offsets: np.ndarray
    prize_cells: np.ndarray
    obstacle_offsets: np.ndarray
    obstacle_cells: np.ndarray


def _run(
    world: WorldConfig,
    layout: str | None,
    seeds: np.ndarray,
    p_obstacle: np.ndarray,
    p_chase: np.ndarray,
    actions,
    lengths: np.ndarray,
    partial: bool = False,
) -> _Played:
    """Play episode ``i``'s ``lengths[i]`` actions from seed ``seeds[i]`` (one compiled loop
    for all); ``ValueError`` if one ends before its actions do or, unless ``partial``, has
    not ended after them."""
    m = world.size
    seeds = np.ascontiguousarray(seeds, dtype=np.int64)
    lengths = np.asarray(lengths, dtype=np.int64)
    starts = np.zeros(len(lengths) + 1, dtype=np.int64)
    np.cumsum(lengths, out=starts[1:])
    n = int(starts[-1])
    acts = np.ascontiguousarray(actions, dtype=np.int64)
    if acts.ndim != 1 or len(acts) != n or np.any(lengths < 1):
        raise ValueError("actions must be a non-empty list of integers 0..3 per episode")
    if acts.min() < 0 or acts.max() > 3:
        raise ValueError("actions must be integers 0..3 (Up, Down, Left, Right)")
    if layout is not None:
        start = StartMap(True, *parse_layout(layout, size=m).arrays())
    else:
        world.require_random_maps()
        start = random_start()
    pos = np.zeros((n, 4), dtype=np.int64)
    reward = np.zeros(n)
    flags = np.zeros(n, dtype=np.int64)
    po = np.ascontiguousarray(p_obstacle, dtype=np.float64)
    pc = np.ascontiguousarray(p_chase, dtype=np.float64)
    prize_offsets = np.zeros(n + 1, dtype=np.int64)
    obstacle_offsets = np.zeros(n + 1, dtype=np.int64)
    # Room for the cells: a guess from the probabilities, doubled until it holds them all.
    room = [int(n * (1.5 * p * m * m + 8)) for p in (world.p_prize, float(po.max()))]
    while True:
        cells = np.zeros(room[0], dtype=np.int16)
        obstacle_cells = np.zeros(room[1], dtype=np.int16)
        bad = _play_many(
            seeds, po, pc, world.params(), world.p_prize, world.rules.map_code, m, start, acts,
            starts, pos, reward, flags, prize_offsets, cells, obstacle_offsets, obstacle_cells,
        )  # fmt: skip
        if bad > -2:
            break
        room = [2 * r + n for r in room]
    if bad >= 0:
        raise ValueError(
            f"episode {bad} (seed {int(seeds[bad])}) ends before its last action: actions "
            "after its end cannot be played"
        )
    ends = starts[1:] - 1
    if not partial and np.any((flags[ends] & F_DONE) == 0):
        bad = int(np.flatnonzero((flags[ends] & F_DONE) == 0)[0])
        raise ValueError(f"episode {bad} (seed {int(seeds[bad])}) has not ended after its actions")
    return _Played(
        pos, reward, flags, prize_offsets, cells[: prize_offsets[-1]], obstacle_offsets,
        obstacle_cells[: obstacle_offsets[-1]],
    )  # fmt: skip


def replay_many(
    template: EpisodeSettings,
    seeds: np.ndarray,
    p_obstacle: np.ndarray,
    p_chase: np.ndarray,
    actions: np.ndarray,
    lengths: np.ndarray,
    agent_seeds: np.ndarray | None = None,
) -> pa.Table:
    """The demonstrations table of many finished episodes that share ``template``'s settings
    but for their seed, ``p_obstacle`` and ``p_chase`` (checked by the caller): episode ``i``
    plays the next ``lengths[i]`` of ``actions`` from seed ``seeds[i]``, through the rules
    core in one compiled loop. ``ValueError`` if an episode ends before its actions do or has
    not ended after them."""
    lengths = np.asarray(lengths, dtype=np.int64)
    run = _run(template.world, template.layout, seeds, p_obstacle, p_chase, actions, lengths)
    n = len(run.reward)
    e = len(lengths)
    settings: dict[str, object] = {k: [v] * e for k, v in template.row().items()}
    settings["seed"] = np.asarray(seeds, dtype=np.int64)
    settings["p_obstacle"] = np.asarray(p_obstacle, dtype=np.float64)
    settings["p_chase"] = np.asarray(p_chase, dtype=np.float64)
    if agent_seeds is not None:
        settings["agent_seed"] = np.asarray(agent_seeds, dtype=np.int64)
    f = run.flags
    return decisions_table(
        lengths=lengths,
        first_episode=0,
        agent=run.pos[:, 0:2],
        predator=run.pos[:, 2:4],
        prize_offsets=run.prize_offsets,
        prize_cells=run.prize_cells,
        obstacle_offsets=run.obstacle_offsets,
        obstacle_cells=run.obstacle_cells,
        action=actions,
        reward=run.reward,
        terminated=(f & (F_CAPTURED | F_SUCCESS)) != 0,
        truncated=(f & F_TRUNCATED) != 0,
        captured=(f & F_CAPTURED) != 0,
        success=(f & F_SUCCESS) != 0,
        actor=pa.repeat(pa.scalar(template.policy, pa.string()), n),
        advice_shown=np.zeros(n, dtype=bool),
        settings=settings,
    )


def replay_actions(
    settings: EpisodeSettings,
    actions,
    actor: tuple[str, ...] = (),
    advice_shown=None,
    partial: bool = False,
) -> DemoEpisode:
    """The episode that ``actions`` play from ``settings``' start (its seed's map and
    predator, or its layout), under its world's rules.

    ``ValueError`` if the episode ends before the last action (or, unless ``partial``, has
    not ended after it)."""
    acts = np.asarray(actions, dtype=np.int64).ravel()
    if len(acts) == 0:
        raise ValueError("actions must be a non-empty list of integers 0..3")
    w = settings.world
    n = len(acts)
    run = _run(w, settings.layout, np.array([settings.seed]), np.array([w.p_obstacle]),
               np.array([w.p_chase]), acts, np.array([n]), partial)  # fmt: skip
    f = run.flags
    return DemoEpisode(
        settings=settings,
        agent=run.pos[:, 0:2].astype(np.int16),
        predator=run.pos[:, 2:4].astype(np.int16),
        prize_counts=np.diff(run.prize_offsets),
        prize_cells=run.prize_cells,
        obstacle_cells=run.obstacle_cells[: run.obstacle_offsets[1]],
        action=acts.astype(np.int8),
        reward=run.reward,
        terminated=(f & (F_CAPTURED | F_SUCCESS)) != 0,
        truncated=(f & F_TRUNCATED) != 0,
        captured=(f & F_CAPTURED) != 0,
        success=(f & F_SUCCESS) != 0,
        actor=actor,
        advice_shown=np.zeros(n, dtype=bool) if advice_shown is None else np.asarray(advice_shown),
    )


_COMPARED = ("agent", "predator", "prize_counts", "prize_cells", "obstacle_cells", "reward",
             "terminated", "captured", "success")  # fmt: skip


def verify(demos: Demos) -> int:
    """Replay every episode of ``demos`` from its seed and actions and compare it with the
    recorded rows; returns the decisions checked, or raises :class:`DemosError` at the first
    difference (naming the episode, the step and the column).

    ``truncated`` may differ on an episode's last row only where the recorder's own time
    limit (Gymnasium's ``TimeLimit``) ended it before the world's step limit."""
    where = demos.path or "demonstrations"
    for e in range(demos.n_episodes):
        rec = demos.episode(e)
        try:
            again = replay_actions(rec.settings, rec.action, partial=True)
        except ValueError as exc:
            raise DemosError(f"{where}: episode {e} does not replay: {exc}") from None
        for name in _COMPARED:
            a, b = getattr(rec, name), getattr(again, name)
            if a.shape != b.shape or not np.array_equal(a, b):
                raise DemosError(f"{where}: episode {e} differs from its replay in {name}"
                                 f"{_first_difference(rec, again, name)}")
        t_rec, t_again = rec.truncated, again.truncated
        if not np.array_equal(t_rec[:-1], t_again[:-1]) or (t_again[-1] and not t_rec[-1]):
            raise DemosError(f"{where}: episode {e} differs from its replay in truncated")
        if not (t_rec[-1] or again.terminated[-1]):
            raise DemosError(f"{where}: episode {e} has not ended where its replay ends")
    return len(demos)


def _first_difference(rec: DemoEpisode, again: DemoEpisode, name: str) -> str:
    a, b = getattr(rec, name), getattr(again, name)
    if name in ("prize_cells", "obstacle_cells") or a.shape != b.shape:
        return ""
    bad = np.flatnonzero((a != b).reshape(len(a), -1).any(axis=1))
    return f" at step {int(bad[0])}" if len(bad) else ""
