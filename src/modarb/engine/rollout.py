"""The batched rollout engine: many trials under one arbitrator, in compiled code.

Trial ``t`` is a pure function of its seed and settings: its map and predator draw from
stream ``STREAM_WORLD`` of ``seeds[t]``, its arbitrator from ``STREAM_AGENT``. Trials run in
parallel over the cores (chunks on a thread pool; the compiled kernel releases the GIL); since
no trial shares state or randomness with
another, results are identical for any thread count and any split into chunks, and each
trial is step for step the episode that ``modarb/PredatorPrize-v0`` plays with
:class:`~modarb.arbitration.agent.ModularAgent` for the same seed.

The static obstacles' share of each decision is computed once per map and agent cell, on
the agent's first visit to the cell (see each arbitrator's ``prepare``; Module Selection's
engine waits for a visit at which an obstacle could win, see
:func:`~modarb.arbitration.selection.outranked`).
"""

from __future__ import annotations

import threading
from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait
from dataclasses import dataclass, fields, replace
from collections.abc import Iterator, Mapping
from typing import NamedTuple

import numba
import numpy as np
from numba import njit

from modarb.arbitration import (
    COMBINATION,
    NEGOTIATED_W,
    PLUGIN,
    SELECTION,
    VOTING,
    Arbitrator,
    combination,
    get_arbitrator,
    negotiated_w,
    selection,
    voting,
)
from modarb.arbitration.interface import Tables
from modarb.arbitration.rules import (
    AGENT_RULES,
    VISION_PLANES,
    AgentRules,
    ArbParams,
    agent_rules,
)
from modarb.domain.config import WorldConfig, check_probability
from modarb.domain.layout import Map
from modarb.domain.rng import (
    STREAM_AGENT,
    STREAM_WORLD,
    argmax4_tie,
    check_seed,
    greedy_or_softmax,
    greedy_sets,
    stream_state,
)
from modarb.domain.rules import (
    AC,
    AR,
    F_CAPTURED,
    F_COLLECTED,
    F_DONE,
    F_ON_OBSTACLE,
    F_SUCCESS,
    F_TRUNCATED,
    N_ACTIONS,
    N_PREDATOR_ACTIONS,
    N_STATE,
    PC,
    PR,
    STEPS,
    Params,
    StartMap,
    random_map,
    random_start,
    start_trial,
    step,
    trial_params,
    world_rules,
)
from modarb.modules.artifact import ModuleSet
from modarb.modules.relstate import index_lut, offset_row
from modarb.schema import published_reward

# Integer columns of the raw output.
(
    I_N_PRIZES,
    I_N_OBSTACLES,
    I_SUCCESS,
    I_CAPTURED,
    I_TRUNCATED,
    I_STEPS,
    I_COLLECTED,
    I_HITS,
    I_PRIZE_STEPS,
) = range(9)
N_INT = 9
# Float columns.
F_CUM_REWARD = 0
N_FLOAT = 1
# Columns of a recorded trajectory: action, then positions after the step.
REC_ACTION, REC_AR, REC_AC, REC_PR, REC_PC = range(5)


@njit(cache=True)
def list_objects(prize, obstacle, obs_r, obs_c, prize_r, prize_c) -> tuple[int, int]:
    """Write the cells of the obstacles and of the prizes, row-major, into ``obs_r/obs_c``
    and ``prize_r/prize_c`` (each at least ``m * m`` long); returns both counts. Written
    without branches (every cell is written, the count moves on where there is an object):
    a random map's cells would mispredict them."""
    m = prize.shape[0]
    n_obs = 0
    n_prize = 0
    for r in range(m):
        for c in range(m):
            obs_r[n_obs] = r
            obs_c[n_obs] = c
            n_obs += 1 if obstacle[r, c] else 0
            prize_r[n_prize] = r
            prize_c[n_prize] = c
            n_prize += 1 if prize[r, c] else 0
    return n_obs, n_prize


@njit(cache=True)
def drop_prize(prize_r, prize_c, n_prize: int, r: int, c: int) -> int:
    """Remove the prize at ``(r, c)`` from the first ``n_prize`` entries, keeping row-major
    order; returns the new count."""
    k = 0
    for i in range(n_prize):
        if prize_r[i] != r or prize_c[i] != c:
            prize_r[k] = prize_r[i]
            prize_c[k] = prize_c[i]
            k += 1
    return k


@njit(cache=True, inline="always")
def _prepare_rows(t, obs_rows, n_obs, field, slot) -> int:
    """A user decision's ``prepare``: ``slot[:count]`` = the seen obstacles' rows, in order."""
    for j in range(n_obs):
        slot[j] = obs_rows[j]
    return n_obs


@njit(cache=True, inline="always")
def _decide_rows(fn, t, field, slot, count, pred_row, prize_rows, n_prize, rng, buf, work) -> int:
    """A user decision ``fn(q, w, n, tau, rng, scores)`` on the Q rows and weights of the
    instances in sight, gathered (into ``work``) in modarb's instance order (as ModularAgent
    passes them)."""
    has_pred = 1 if pred_row >= 0 else 0
    n = count + has_pred + n_prize
    q = work[: 4 * n].reshape((n, 4))
    w = work[4 * n : 5 * n]
    for j in range(count):
        w[j] = t.W[0, slot[j]]
        for b in range(4):
            q[j, b] = t.Q[0, slot[j], b]
    if has_pred:
        w[count] = t.W[1, pred_row]
        for b in range(4):
            q[count, b] = t.Q[1, pred_row, b]
    for i in range(n_prize):
        k = count + has_pred + i
        w[k] = t.W[2, prize_rows[i]]
        for b in range(4):
            q[k, b] = t.Q[2, prize_rows[i], b]
    for b in range(4):
        buf[b] = 0.0
    a = fn(q, w, n, t.tau, rng, buf)
    if a < 0 or a > 3:
        raise ValueError("a user arbitrator returned an action outside 0..3")
    return a


@njit(cache=True, inline="always")
def _in_sight(lut, obj_r, obj_c, n, ar, ac, vision, rows) -> int:
    """``rows[:k]`` = the relative-state rows of the first ``n`` objects at ``obj_r/obj_c``
    that the agent at ``(ar, ac)`` sees (within ``vision`` cells on both axes), in order;
    returns ``k``."""
    k = 0
    for j in range(n):
        dr = obj_r[j] - ar
        dc = obj_c[j] - ac
        if abs(dr) <= vision and abs(dc) <= vision:
            rows[k] = offset_row(lut, dr, dc)
            k += 1
    return k


class Work(NamedTuple):
    """One thread's work arrays for the compiled kernel (made in Python by :func:`work_arrays`,
    so that the compiled code allocates nothing; see :func:`_run_chunk`)."""

    wrng: np.ndarray
    arng: np.ndarray
    state: np.ndarray
    prize: np.ndarray
    obstacle: np.ndarray
    obs_r: np.ndarray
    obs_c: np.ndarray
    prize_r: np.ndarray
    prize_c: np.ndarray
    field: np.ndarray
    counts: np.ndarray
    obs_rows: np.ndarray
    prize_rows: np.ndarray
    buf: np.ndarray
    """``float64[N_ACTIONS]``: the decisions' scratch."""
    pscratch: np.ndarray
    """``float64[N_PREDATOR_ACTIONS]``: the predator's choice's scratch."""
    comp: np.ndarray
    work: np.ndarray
    slot_store: np.ndarray
    """``int64[k * m * m]``: room for the per-cell obstacle slots of maps with up to ``k``
    obstacles; a trial whose map has more stops the kernel (see :func:`_run_chunk`)."""
    need: np.ndarray
    """``int64[1]``: the slot room the stopping trial needs."""


_PAD = 64
"""Bytes of padding around every work array: two threads' arrays never share a cache line."""
SLOT_WIDTH = 128
"""Obstacles per map that a fresh :class:`Work` has slot room for (it grows on demand)."""


def _padded(shape, dtype) -> np.ndarray:
    """A zeroed C-contiguous array of ``shape`` that starts on a :data:`_PAD`-byte boundary,
    with at least :data:`_PAD` unused bytes on each side."""
    dtype = np.dtype(dtype)
    size = int(np.prod(shape)) * dtype.itemsize
    raw = np.zeros(size + 3 * _PAD, np.uint8)
    start = _PAD + (-raw.ctypes.data) % _PAD
    return raw[start : start + size].view(dtype).reshape(shape)


def work_arrays(m: int, width: int = 0) -> Work:
    """A fresh :class:`Work` for ``m x m`` maps, with slot room for ``width`` obstacles per
    map (default ``min(m * m, SLOT_WIDTH)``)."""
    cells = m * m
    width = max(1, width or min(cells, SLOT_WIDTH))
    i64 = np.int64
    return Work(
        wrng=_padded(1, np.uint64),
        arng=_padded(1, np.uint64),
        state=_padded(N_STATE, i64),
        prize=_padded((m, m), np.uint8),
        obstacle=_padded((m, m), np.uint8),
        obs_r=_padded(cells, i64),
        obs_c=_padded(cells, i64),
        prize_r=_padded(cells, i64),
        prize_c=_padded(cells, i64),
        field=_padded((cells, 12), np.float64),
        counts=_padded(cells, i64),
        obs_rows=_padded(cells, i64),
        prize_rows=_padded(cells, i64),
        buf=_padded(N_ACTIONS, np.float64),
        pscratch=_padded(N_PREDATOR_ACTIONS, np.float64),
        comp=_padded(3, np.float64),
        work=_padded(5 * (cells + 1), np.float64),  # every cell's object and the predator
        slot_store=_padded(cells * width, i64),
        need=_padded(1, i64),
    )


class Batch(NamedTuple):
    """The trials of one kernel call, in play order (``[n]`` arrays)."""

    seeds: np.ndarray
    """``int64``: each trial's seed (its world and agent streams)."""
    p_obstacle: np.ndarray
    """``float64``: each trial's p_obstacle (unused on a fixed map)."""
    p_chase: np.ndarray
    """``float64``: each trial's p_chase."""


class World(NamedTuple):
    """The world every trial of a call plays, and how the agent's modules see it."""

    params: Params
    """The world's parameters (:meth:`~modarb.domain.config.WorldConfig.params`); each trial
    replaces ``p_chase`` with its own."""
    m: int
    """The grid's side."""
    p_prize: float
    map_draw: int
    """The map-draw rule code (``MAP_EXCLUSIVE`` or ``MAP_INDEPENDENT``)."""
    vision: np.ndarray
    """``int64[3]``: how far the obstacle, predator and prize classes are seen."""
    lut: np.ndarray
    """The relative-state index table (:func:`~modarb.modules.relstate.index_lut`)."""


class Outputs(NamedTuple):
    """Where the kernel writes: per-trial metrics, and trajectories when ``record``."""

    ints: np.ndarray
    """``int64[n, N_INT]``: the integer columns (``I_*``) of each trial of the batch."""
    floats: np.ndarray
    """``float64[n, N_FLOAT]``: the float columns (``F_*``)."""
    rec: np.ndarray
    """``int64[k, limit, 5]``: with ``record``, trial ``i``'s trajectory goes to ``rec[i -
    first]`` (step ``s``'s action and the positions after it in row ``s``; ``REC_*``)."""
    record: bool
    first: int
    """The trial whose trajectory goes to ``rec[0]``."""


@njit(cache=True, inline="always")
def _write_outcome(o, n_prize, n_obs, flags, steps, collected, hits, prize_steps) -> None:
    """One trial's integer columns (``I_*``) into ``o``."""
    o[I_N_PRIZES] = n_prize
    o[I_N_OBSTACLES] = n_obs
    o[I_SUCCESS] = 1 if flags & F_SUCCESS else 0
    o[I_CAPTURED] = 1 if flags & F_CAPTURED else 0
    o[I_TRUNCATED] = 1 if flags & F_TRUNCATED else 0
    o[I_STEPS] = steps
    o[I_COLLECTED] = collected
    o[I_HITS] = hits
    o[I_PRIZE_STEPS] = prize_steps


@njit(cache=True, nogil=True, _nrt=False)
def _run_chunk(lo, hi, fn, t, batch, world, start, out, w) -> int:
    """Play trials ``lo .. hi - 1`` of ``batch`` (a :class:`Batch`) in ``world`` (a
    :class:`World`), their metrics written to ``out`` (an :class:`Outputs`); returns ``hi``,
    or the first trial not played when its map has more obstacles than ``w.slot_store`` has
    room for (``w.need[0]`` is then the room it needs; the caller grows the store and calls
    again from there: trials share nothing, so this changes no result).

    The engine's one compiled entry point, called without the GIL (threads run chunks side
    by side) and compiled without numba's reference counting (``_nrt=False``): it allocates
    nothing (``w``, a :class:`Work`, holds the work arrays, owned by the caller for the whole
    call), so the step loop makes no atomic reference-count updates (they cost about a
    quarter of a step when this loop was reference counted). The trial loop and the step
    loop are one compiled function: numba links a called function's code into its caller and
    optimises and compiles it once more there, which a separate step function cost. Its
    arguments are named tuples of arrays and numbers (no jitclass: numba's disk cache keeps
    those).

    Per trial the map is :func:`~modarb.domain.rules.start_trial`'s: ``start`` (a
    :class:`~modarb.domain.rules.StartMap`) when fixed, every trial then playing that map
    with the predator's draws starting at the beginning of the world stream (as
    ``env.reset(seed=seed, options={"layout": ...})`` does), else a random map drawn from
    stream ``STREAM_WORLD`` (the arbitrator drawing from ``STREAM_AGENT``). Then its steps
    are played in place.

    The decision reads ``t`` (the stacked tables of the obstacle, predator and prize
    classes, the temperature, the rule codes; see
    :class:`~modarb.arbitration.interface.Tables`): it is the built-in engine code of
    ``t.kind`` (an engine id of the registry, a runtime value: one compiled kernel serves
    every built-in arbitrator) or, for :data:`~modarb.arbitration.PLUGIN`,
    :func:`_prepare_rows` (once per agent cell) and :func:`_decide_rows` (every step) with
    the user decision ``fn``: ``None`` for the built-ins (numba then prunes that branch at
    compile time), or a first-class function of the type :data:`DECISION_TYPE`, for which
    :func:`_user_kernel` compiles this function once more, so that one kernel serves every
    user arbitrator. ``w.work`` is ``float64[>= 5 (m * m + 1)]`` scratch for the decisions.
    """
    m = world.m
    cells = m * m
    lut = world.lut
    state = w.state
    prize = w.prize
    obstacle = w.obstacle
    prize_r = w.prize_r
    prize_c = w.prize_c
    counts = w.counts
    prize_rows = w.prize_rows
    arng, buf, work = w.arng, w.buf, w.work
    v_obs = world.vision[0]
    v_pred = world.vision[1]
    v_prize = world.vision[2]
    see_all_prizes = v_prize >= m
    kind = t.kind
    for i in range(lo, hi):
        seed = batch.seeds[i]
        params = trial_params(world.params, batch.p_chase[i])
        w.wrng[0] = stream_state(seed, STREAM_WORLD)
        arng[0] = stream_state(seed, STREAM_AGENT)
        start_trial(start, m, world.p_prize, batch.p_obstacle[i], world.map_draw, w.wrng,
                    state, prize, obstacle)  # fmt: skip
        n_obs, n_prize = list_objects(prize, obstacle, w.obs_r, w.obs_c, prize_r, prize_c)
        width = max(n_obs, 1)
        if w.slot_store.shape[0] < cells * width:
            w.need[0] = cells * width
            return i
        slots = w.slot_store[: cells * width].reshape((cells, width))
        for j in range(cells):
            counts[j] = -1  # no agent cell prepared yet
        rec = out.rec[i - out.first] if out.record else out.rec[0]
        n_left = n_prize  # prizes still on the map
        cum = 0.0
        collected = 0
        hits = 0
        prize_steps = 0
        flags = 0
        while True:
            ar = state[AR]
            ac = state[AC]
            cell = ar * m + ac
            dr = state[PR] - ar
            dc = state[PC] - ac
            pred_row = -1
            if abs(dr) <= v_pred and abs(dc) <= v_pred:
                pred_row = offset_row(lut, dr, dc)
            n_seen = 0
            if see_all_prizes:  # no vision test per prize
                for j in range(n_left):
                    prize_rows[j] = offset_row(lut, prize_r[j] - ar, prize_c[j] - ac)
                n_seen = n_left
            else:
                n_seen = _in_sight(lut, prize_r, prize_c, n_left, ar, ac, v_prize, prize_rows)
            prize_steps += n_seen
            fc = w.field[cell]
            sc = slots[cell]
            cnt = counts[cell]
            if (
                cnt < 0
                and kind == SELECTION
                and selection.outranked(t, pred_row, prize_rows, n_seen)
            ):
                fc[0] = -np.inf  # no obstacle can win at this step: the cell waits unprepared
                cnt = 0
            elif cnt < 0:
                k = _in_sight(lut, w.obs_r, w.obs_c, n_obs, ar, ac, v_obs, w.obs_rows)
                if kind == COMBINATION:
                    cnt = combination.prepare(t, w.obs_rows, k, fc, sc)
                elif kind == SELECTION:
                    cnt = selection.prepare(t, w.obs_rows, k, fc, sc)
                elif kind == VOTING:
                    cnt = voting.prepare(t, w.obs_rows, k, fc, sc)
                elif kind == NEGOTIATED_W:
                    cnt = negotiated_w.prepare(t, w.obs_rows, k, fc, sc)
                elif fn is not None:
                    cnt = _prepare_rows(t, w.obs_rows, k, fc, sc)
                counts[cell] = cnt
            # The built-ins' dispatch is written here, not in an inlined helper: a helper
            # inlining the four decisions cost the engine's compile about 2 s CPU.
            a = 0
            if kind == COMBINATION:
                a = combination.decide(
                    t, fc, sc, cnt, pred_row, prize_rows, n_seen, arng, buf, work
                )
            elif kind == SELECTION:
                a = selection.decide(t, fc, sc, cnt, pred_row, prize_rows, n_seen, arng, buf, work)
            elif kind == VOTING:
                a = voting.decide(t, fc, sc, cnt, pred_row, prize_rows, n_seen, arng, buf, work)
            elif kind == NEGOTIATED_W:
                a = negotiated_w.decide(
                    t, fc, sc, cnt, pred_row, prize_rows, n_seen, arng, buf, work
                )
            elif fn is not None:
                a = _decide_rows(fn, t, fc, sc, cnt, pred_row, prize_rows, n_seen, arng, buf, work)
            flags = step(state, prize, obstacle, a, params, w.wrng, w.comp, w.pscratch)
            cum += w.comp[0] + w.comp[1] + w.comp[2]
            if out.record:
                s = state[STEPS] - 1
                rec[s, REC_ACTION] = a
                rec[s, REC_AR] = state[AR]
                rec[s, REC_AC] = state[AC]
                rec[s, REC_PR] = state[PR]
                rec[s, REC_PC] = state[PC]
            if flags & F_COLLECTED:
                collected += 1
                n_left = drop_prize(prize_r, prize_c, n_left, state[AR], state[AC])
            if flags & F_ON_OBSTACLE:
                hits += 1
            if flags & F_DONE:
                break
        _write_outcome(out.ints[i], n_prize, n_obs, flags, state[STEPS], collected, hits,
                       prize_steps)  # fmt: skip
        out.floats[i, F_CUM_REWARD] = cum
    return hi


DECISION_ARGS = (
    numba.types.float64[:, ::1],
    numba.types.float64[::1],
    numba.types.int64,
    numba.types.float64,
    numba.types.uint64[::1],
    numba.types.float64[::1],
)
"""numba types of a user decision's arguments ``(q, w, n, tau, rng, scores)``."""
DECISION_TYPE = numba.types.FunctionType(numba.types.int64(*DECISION_ARGS))
"""numba type of a user decision as the engine calls it: ``int64(q, w, n, tau, rng, scores)``."""
_USER_KERNELS: dict[tuple, object] = {}


def _user_kernel(args: tuple):
    """:func:`_run_chunk` compiled for a user decision and the argument types of ``args`` (the
    arguments after ``lo, hi, fn`` but for the work arrays): compiled with an explicit
    signature on first use, under
    modarb's code-keyed numba cache, so later processes load it from disk."""
    key = tuple(numba.typeof(a) for a in args)
    kernel = _USER_KERNELS.get(key)
    if kernel is None:
        from modarb import _jitcache

        work = numba.typeof(work_arrays(1))
        sig = numba.types.int64(numba.types.int64, numba.types.int64, DECISION_TYPE, *key, work)
        previous = _jitcache.use_code_keyed_cache()
        try:
            kernel = njit(sig, cache=True, nogil=True, _nrt=False)(_run_chunk.py_func)
        finally:
            _jitcache.restore(previous)
        _USER_KERNELS[key] = kernel
    return kernel


def check_decision(arb: Arbitrator) -> None:
    """Raise ``ValueError`` unless the engine can run ``arb`` (a built-in, or a user
    decision that numba compiles for :data:`DECISION_ARGS` and that returns an integer)."""
    if arb.kind != PLUGIN:
        return
    if not arb.compiled:
        raise ValueError(
            f"arbitrator {arb.name!r}: the rollout engine needs its decide to be a numba "
            f"@njit function of (q, w, n, tau, rng, scores) (register(..., "
            f"decide=numba.njit(f))); it is a plain Python function, which ModularAgent runs "
            f"as it is"
        )
    from numba.core.errors import NumbaError

    try:
        arb.decide.compile(DECISION_ARGS)  # type: ignore[union-attr]
        ret = arb.decide.overloads[DECISION_ARGS].signature.return_type  # type: ignore[union-attr]
    except (NumbaError, KeyError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(
            f"arbitrator {arb.name!r}: its decide does not compile for (q float64[n, 4], w "
            f"float64[n], n int64, tau float64, rng uint64[1], scores float64[4]): {first}"
        ) from None
    if ret != numba.types.int64:
        raise ValueError(
            f"arbitrator {arb.name!r}: its decide must return an integer action (int64), "
            f"numba infers {ret}"
        )


def _play_range(kernel, lo: int, hi: int, args: tuple, work: list[Work], m: int) -> None:
    """``kernel`` over trials ``lo .. hi - 1`` with the work arrays ``work[0]``, giving them
    more slot room (and calling again from the trial that needed it) whenever a map has more
    obstacles than they have room for."""
    while lo < hi:
        lo = kernel(lo, hi, *args, work[0])
        if lo < hi:
            need = int(work[0].need[0])
            work[0] = work[0]._replace(slot_store=_padded(need, np.int64))


def _threads(n: int) -> int:
    """Engine threads for ``n`` trials: ``numba.get_num_threads()``, at most one per trial."""
    return max(1, min(numba.get_num_threads(), n))


def _dealt(n: int, threads: int) -> tuple[np.ndarray, list[int]]:
    """The order in which :func:`_run_many` plays ``n`` trials on ``threads`` threads, and
    each thread's range in it: the trials dealt out round robin (trial ``i`` to thread ``i %
    threads``), each thread's then one contiguous range ``bounds[k] .. bounds[k + 1] - 1``.
    Every thread thus plays a sample of the whole batch (trial lengths vary by three orders
    of magnitude, settings by chunk), in one call without the GIL."""
    parts = [np.arange(k, n, threads) for k in range(threads)]
    bounds = np.cumsum([0] + [len(part) for part in parts]).tolist()
    return np.concatenate(parts), bounds


ENGINE_CHUNK_TRIALS = 4096
"""Most trials of one call into the compiled engine from :func:`_run_many` (about a second
at most at the thesis's sizes, usually far less): between calls Ctrl-C reaches the batch."""


def _run_many(kernel, bounds: list[int], m: int, *args) -> None:
    """``kernel(lo, hi, *args, work)`` over trials ``bounds[k] .. bounds[k + 1] - 1`` of
    ``m x m`` maps, one thread per range (:func:`_dealt`), each with its own work arrays
    (:func:`work_arrays`). A thread takes the GIL only to start and to end, so the engine
    plays on while the caller's threads run Python (a sweep storing its last chunk). One
    kernel serves every built-in arbitrator and rule set (the arbitrator's id and the rule
    codes are runtime values). Trials share no state, so the split never changes a result.

    Each thread plays its range in calls of at most :data:`ENGINE_CHUNK_TRIALS` trials, so
    Ctrl-C reaches a long batch between two of them: in this thread directly, and the
    other threads stop at their next call once this one is interrupted."""
    stop = threading.Event()

    def worker(k: int) -> None:
        work = [work_arrays(m)]
        lo, hi = bounds[k], bounds[k + 1]
        try:
            while lo < hi and not stop.is_set():
                part = min(hi, lo + ENGINE_CHUNK_TRIALS)
                _play_range(kernel, lo, part, args, work, m)
                lo = part
        except BaseException:
            stop.set()  # the other threads end after their current call
            raise

    if len(bounds) == 2:
        worker(0)
        return
    with ThreadPoolExecutor(len(bounds) - 1) as pool:
        futures = [pool.submit(worker, k) for k in range(len(bounds) - 1)]
        try:
            wait(futures, return_when=FIRST_EXCEPTION)  # (Ctrl-C lands here, in this thread)
            for f in futures:
                f.result()
        except BaseException:
            stop.set()  # the others end after their current call, then this re-raises
            raise


def perc_collected(collected: np.ndarray, n_prizes: np.ndarray) -> np.ndarray:
    """``float64``: percent of each trial's prizes collected; 100 for a map without prizes
    (nothing was left to collect). The engine's record only: stored trials hold the fraction
    (:func:`modarb.schema.collected_fraction`, every rate of a run is a fraction)."""
    c = np.asarray(collected, dtype=np.float64)
    n = np.asarray(n_prizes)
    return np.where(n > 0, 100.0 * c / np.maximum(n, 1), 100.0)


@dataclass(frozen=True)
class TrialResults:
    """Per-trial metrics, one array per column (thesis Chapter 3, section 1)."""

    seed: np.ndarray  # int64
    p_obstacle: np.ndarray  # float64
    p_chase: np.ndarray  # float64
    n_prizes: np.ndarray  # int64
    n_obstacles: np.ndarray  # int64
    success: np.ndarray  # bool
    captured: np.ndarray  # bool
    truncated: np.ndarray  # bool
    steps: np.ndarray  # int64
    cum_reward: np.ndarray  # float64
    collected: np.ndarray  # int64
    perc_collected: np.ndarray
    """float64: percent of the map's prizes, the engine's own record (the golden digests pin
    it); a stored trial holds the fraction, :func:`modarb.schema.collected_fraction`."""
    obstacle_hits: np.ndarray  # int64
    cum_reward_published: np.ndarray
    """float64: cum_reward as the original experiment's tables count it
    (:func:`modarb.schema.published_reward` with the world's r_predator)."""
    prize_steps: np.ndarray  # int64: sum over steps of the prizes seen before the step

    def __len__(self) -> int:
        return int(self.seed.shape[0])

    def columns(self) -> dict[str, np.ndarray]:
        """The per-trial metrics by name (``prize_steps``, a cost diagnostic, left out)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "prize_steps"}

    @property
    def instance_steps(self) -> int:
        """Module instances consulted, summed over all steps of all trials."""
        return int(self.prize_steps.sum() + ((self.n_obstacles + 1) * self.steps).sum())

    @property
    def total_steps(self) -> int:
        return int(self.steps.sum())


@dataclass(frozen=True)
class EnginePlan:
    """Everything the compiled engine needs, checked once in Python."""

    kind: int
    tau: float
    world: WorldConfig
    agent: AgentRules
    lut: np.ndarray
    Q: np.ndarray
    """``float64[3, S, 4]``: Q tables of the obstacle, predator and prize classes."""
    W: np.ndarray
    """``float64[3, S]``: the per-state strengths the arbitrator reads, same order."""
    G: np.ndarray
    """``int64[3, S]``: unique greedy actions (-1 where tied), same order."""
    vision: np.ndarray
    """``int64[3]``: how far each class is seen (the world's size: everything)."""
    T: np.ndarray
    """``int64[3, S, 5]``: each state's greedy actions (:func:`~modarb.domain.rng.greedy_sets`),
    same order."""
    V: np.ndarray
    """``float64[3, S, 4]``: the votes of Module Voting's engine (see
    :class:`~modarb.arbitration.interface.Tables`), empty for the other arbitrators."""
    decide: object = None
    """A user arbitrator's compiled decision (``kind`` is then
    :data:`~modarb.arbitration.PLUGIN`), else ``None``."""

    def tables(self) -> Tables:
        """What the compiled decisions read (:class:`~modarb.arbitration.interface.Tables`)."""
        w0 = float(self.W[0].max()) if self.W[0].size else -np.inf
        return Tables(
            self.kind, self.Q, self.W, self.G, self.T, self.V, w0, self.tau, self.agent.params()
        )


def thesis_classes(modules: ModuleSet) -> tuple[str, str, str]:
    """The names of the obstacle, predator and prize classes, in the engine's instance order,
    or ``ValueError`` unless there is exactly one class per observation plane (the thesis
    world that the compiled engine and the in-task learners play)."""
    names = []
    for plane in VISION_PLANES:
        classes = modules.on_plane(plane)
        if len(classes) != 1:
            raise ValueError(
                f"the rollout engine needs exactly one module class on plane "
                f"{plane!r}, the modules have {[c.name for c in classes]}; "
                f"use ModularAgent for other sets"
            )
        names.append(classes[0].name)
    return names[0], names[1], names[2]


def resolve_rules(
    world: WorldConfig | None, rules: object = None, agent: object = None
) -> tuple[WorldConfig, AgentRules]:
    """The world and the agent's rules of a run: ``rules`` (a rule set's name or
    :class:`~modarb.domain.rules.WorldRules`) replaces ``world.rules``; ``agent`` (a name,
    :class:`~modarb.arbitration.rules.AgentRules` or mapping) overrides the agent's rules,
    which default to the rule set of the same name as the world's (standard otherwise)."""
    world = world or WorldConfig()
    if not isinstance(world, WorldConfig):
        raise ValueError(f"world must be a WorldConfig, got {type(world).__name__}")
    if rules is not None:
        world = replace(world, rules=world_rules(rules))
    if agent is None:
        name = rules if isinstance(rules, str) else world.rules.name
        agent = name if name in AGENT_RULES else "standard"
    return world, agent_rules(agent)


def class_vision(modules: ModuleSet, names, agent: AgentRules, size: int) -> np.ndarray:
    """``int64[3]``: how far the obstacle, predator and prize classes are seen: the agent
    rules' override, else each class's own vision, else the whole map (``size``)."""
    out = []
    for i, name in enumerate(names):
        v = agent.vision[i] if agent.vision is not None else modules.by_name(name).vision
        out.append(size if v is None else min(int(v), size))
    return np.array(out, dtype=np.int64)


def plan(
    modules: ModuleSet,
    arbitrator: str,
    world: WorldConfig | None = None,
    tau: float | None = None,
    size_policy: str = "clip",
    rules: object = None,
    agent_rules: object = None,
    class_weights: Mapping[str, float] | None = None,
) -> EnginePlan:
    """Check the arbitrator, the modules, the world and the rules, and gather the engine's
    arrays (see :func:`run_trials` for the arguments).

    The engine plays the thesis world: exactly one module class per observation plane
    (prize, obstacle, predator), all four actions.
    """
    if not isinstance(modules, ModuleSet):
        raise ValueError(f"modules must be a ModuleSet, got {type(modules).__name__}")
    arb = get_arbitrator(arbitrator)
    check_decision(arb)
    modules = modules.weighted(class_weights)
    world, agent = resolve_rules(world, rules, agent_rules)
    if tau is None:
        tau = agent.default_tau(arb.name)
    tau = arb.tau(tau)
    names = thesis_classes(modules)
    lut = index_lut(world.size, modules.size, size_policy)
    Q = np.ascontiguousarray(np.stack([modules.tables[n] for n in names]))
    W = np.ascontiguousarray(np.stack([arb.weights(modules, n) for n in names]))
    G = np.ascontiguousarray(np.stack([modules.greedy[n] for n in names]))
    vision = class_vision(modules, names, agent, world.size)
    V = voting.votes(W, G) if arb.kind == VOTING else np.zeros((3, 0, N_ACTIONS))
    T = greedy_sets(Q)
    return EnginePlan(arb.kind, tau, world, agent, lut, Q, W, G, vision, T, V, arb.decide)


_NO_REC = np.zeros((1, 1, 5), dtype=np.int64)


def _start_map(layout: Map | None, world: WorldConfig) -> StartMap:
    """The engine's :class:`~modarb.domain.rules.StartMap`: the layout's arrays, or
    placeholders when maps are drawn at random (which needs ``p_prize > 0``)."""
    if layout is None:
        world.require_random_maps()
        return random_start()
    if not isinstance(layout, Map):
        raise ValueError(
            f"layout must be a modarb.domain.layout.Map (see parse_layout), got "
            f"{type(layout).__name__}"
        )
    if layout.size != world.size:
        raise ValueError(
            f"layout is {layout.size} x {layout.size} but world.size is {world.size}; "
            f"pass WorldConfig(size={layout.size})"
        )
    if layout.n_prizes < 1:
        raise ValueError("layout must hold at least one prize")
    state, prize, obstacle = layout.arrays()
    return StartMap(True, state, np.ascontiguousarray(prize), np.ascontiguousarray(obstacle))


def _settings(seeds, p_obstacle, p_chase, world: WorldConfig):
    seeds = np.asarray(seeds)
    if seeds.ndim != 1 or not np.issubdtype(seeds.dtype, np.integer):
        raise ValueError("seeds must be a 1-D array of integers")
    if len(seeds) and (seeds.min() < 0):
        raise ValueError("seeds must be integers in [0, 2**63 - 1]")
    seeds = seeds.astype(np.int64)
    n = len(seeds)

    def column(value, name, default):
        if value is None:
            value = default
        arr = np.asarray(value, dtype=np.float64)
        if arr.ndim == 0:
            arr = np.full(n, float(arr))
        if arr.shape != (n,):
            raise ValueError(f"{name} must be a number or one value per seed")
        bad = ~((arr >= 0.0) & (arr <= 1.0))
        if bad.any():
            check_probability(float(arr[bad][0]), name)
        return np.ascontiguousarray(arr)

    p_obstacle = column(p_obstacle, "p_obstacle", world.p_obstacle)
    p_chase = column(p_chase, "p_chase", world.p_chase)
    if n:
        world.check_p_obstacle(float(p_obstacle.max()))
    return seeds, p_obstacle, p_chase


def run_trials(
    modules: ModuleSet,
    arbitrator: str,
    seeds,
    p_obstacle=None,
    p_chase=None,
    world: WorldConfig | None = None,
    tau: float | None = None,
    size_policy: str = "clip",
    layout: Map | None = None,
    rules: object = None,
    agent_rules: object = None,
    class_weights: Mapping[str, float] | None = None,
) -> TrialResults:
    """Run one trial per seed under ``arbitrator``; returns the per-trial metrics.

    ``p_obstacle`` and ``p_chase`` are numbers or one value per seed (default: ``world``'s).
    ``world`` fixes size, p_prize, max_steps, the rewards and the world's rules. ``rules``
    (``"standard"``, ``"original"`` or a :class:`~modarb.domain.rules.WorldRules`) replaces
    ``world.rules`` and, when it is a name, selects the agent's rules of that name too
    (vision, tie rules, default temperatures; :mod:`modarb.arbitration.rules`), which
    ``agent_rules`` overrides. All checks happen here, before compiled code runs.

    With ``layout`` (a :class:`~modarb.domain.layout.Map` of ``world.size``), every trial
    plays that map, its predator and arbitrator drawing from the seed's streams: trial
    ``s`` is the episode of ``env.reset(seed=s, options={"layout": ...})``. ``p_obstacle``
    must then be left out; its column holds NaN.

    ``class_weights`` multiplies each class's Q values (:meth:`ModuleSet.weighted`), as
    :class:`~modarb.arbitration.agent.ModularAgent` does with the same option.
    """
    p = plan(modules, arbitrator, world, tau, size_policy, rules, agent_rules, class_weights)
    if layout is not None and p_obstacle is not None:
        raise ValueError("p_obstacle must be left out when a layout is given (the map is fixed)")
    seeds, p_obstacle, p_chase = _settings(seeds, p_obstacle, p_chase, p.world)
    if layout is not None:
        p_obstacle = np.full(len(seeds), np.nan)
    return execute(p, seeds, p_obstacle, p_chase, layout)


def kernel_world(world: WorldConfig, vision: np.ndarray, lut: np.ndarray) -> World:
    """The kernel's :class:`World` of ``world`` (its params, size, p_prize and map draw),
    seen with ``vision`` through ``lut``: the one place a world value becomes the kernels'
    arguments (the rollout engine's and the in-task learners')."""
    return World(world.params(), world.size, world.p_prize, world.rules.map_code, vision, lut)


def engine_world(p: EnginePlan) -> World:
    """The kernel's :class:`World` of plan ``p``."""
    return kernel_world(p.world, p.vision, p.lut)


def _kernel(p: EnginePlan, args: tuple) -> tuple:
    """The kernel for plan ``p`` and its arguments after ``lo, hi``: ``(fn, *args)``, where
    ``args`` is ``(tables, batch, world, start, out)``."""
    if p.kind != PLUGIN:
        return _run_chunk, (None, *args)
    return _user_kernel(args), (p.decide, *args)


def execute(
    p: EnginePlan,
    seeds: np.ndarray,
    p_obstacle: np.ndarray,
    p_chase: np.ndarray,
    layout: Map | None = None,
) -> TrialResults:
    """Run checked settings under a checked plan (see :func:`run_trials`)."""
    start = _start_map(layout, p.world)
    n = len(seeds)
    out_i = np.zeros((n, N_INT), dtype=np.int64)
    out_f = np.zeros((n, N_FLOAT), dtype=np.float64)
    if n:
        order, bounds = _dealt(n, _threads(n))
        out = Outputs(np.zeros_like(out_i), np.zeros_like(out_f), _NO_REC, False, 0)
        batch = Batch(seeds[order], p_obstacle[order], p_chase[order])
        kernel, args = _kernel(p, (p.tables(), batch, engine_world(p), start, out))
        _run_many(kernel, bounds, p.world.size, *args)
        out_i[order] = out.ints
        out_f[order] = out.floats
    captured = out_i[:, I_CAPTURED].astype(bool)
    cum = out_f[:, F_CUM_REWARD].copy()
    return TrialResults(
        seed=seeds.copy(),
        p_obstacle=p_obstacle.copy(),
        p_chase=p_chase.copy(),
        n_prizes=out_i[:, I_N_PRIZES].copy(),
        n_obstacles=out_i[:, I_N_OBSTACLES].copy(),
        success=out_i[:, I_SUCCESS].astype(bool),
        captured=captured,
        truncated=out_i[:, I_TRUNCATED].astype(bool),
        steps=out_i[:, I_STEPS].copy(),
        cum_reward=cum,
        collected=out_i[:, I_COLLECTED].copy(),
        perc_collected=perc_collected(out_i[:, I_COLLECTED], out_i[:, I_N_PRIZES]),
        obstacle_hits=out_i[:, I_HITS].copy(),
        cum_reward_published=published_reward(cum, captured, p.world.r_predator),
        prize_steps=out_i[:, I_PRIZE_STEPS].copy(),
    )


def record_trial(
    modules: ModuleSet,
    arbitrator: str,
    seed: int,
    p_obstacle: float | None = None,
    p_chase: float | None = None,
    world: WorldConfig | None = None,
    tau: float | None = None,
    size_policy: str = "clip",
    layout: Map | None = None,
    rules: object = None,
    agent_rules: object = None,
    class_weights: Mapping[str, float] | None = None,
) -> np.ndarray:
    """The trajectory of one engine trial: ``int64[steps, 5]`` rows of
    (action, agent row, agent col, predator row, predator col) after each step.
    Arguments as in :func:`run_trials`."""
    p = plan(modules, arbitrator, world, tau, size_policy, rules, agent_rules, class_weights)
    check_seed(seed)
    if layout is not None and p_obstacle is not None:
        raise ValueError("p_obstacle must be left out when a layout is given (the map is fixed)")
    seeds, po, pc = _settings([seed], p_obstacle, p_chase, p.world)
    return next(trajectories(p, seeds, po, pc, layout)).copy()


RECORD_CALL_STEPS = 1 << 17
"""Steps of trajectory room per kernel call of :func:`trajectories` (about 5 MB): the
trials of one call are recorded side by side."""


def trajectories(
    p: EnginePlan,
    seeds: np.ndarray,
    p_obstacle: np.ndarray,
    p_chase: np.ndarray,
    layout: Map | None = None,
) -> Iterator[np.ndarray]:
    """Each checked trial's trajectory under plan ``p``, one after another (as
    :func:`record_trial`'s): the engine plays up to ``RECORD_CALL_STEPS // limit`` trials per
    call with its recorder on, each into its own rows. The arrays yielded are reused: copy
    what you keep."""
    n = len(seeds)
    limit = p.world.params().limit
    per_call = max(1, min(n, RECORD_CALL_STEPS // limit))
    out = Outputs(
        np.zeros((n, N_INT), dtype=np.int64),
        np.zeros((n, N_FLOAT)),
        np.zeros((per_call, limit, 5), dtype=np.int64),
        True,
        0,
    )
    fixed = (p.tables(), Batch(seeds, p_obstacle, p_chase), engine_world(p),
             _start_map(layout, p.world))  # fmt: skip
    work = [work_arrays(p.world.size)]
    for lo in range(0, n, per_call):
        hi = min(n, lo + per_call)
        kernel, args = _kernel(p, (*fixed, out._replace(first=lo)))
        _play_range(kernel, lo, hi, args, work, p.world.size)
        for i in range(lo, hi):
            yield out.rec[i - lo, : out.ints[i, I_STEPS]]


def _leaf_signatures() -> list[tuple[object, tuple]]:
    """The functions the engine calls out of line (not inlined), each with the argument
    types it passes them: first the map's (which a compile of the engine reaches early),
    then those the step loop calls (reached about halfway). A test checks that the engine's
    own compile writes each of them to numba's cache with exactly these types."""
    t = numba.types
    f8, i8 = t.float64, t.int64
    f1, u1, i1, i2 = t.float64[::1], t.uint64[::1], t.int64[::1], t.int64[:, ::1]
    b2 = t.uint8[:, ::1]
    ap = ArbParams(0, 0, 0.0)
    q = np.zeros((3, 0, 4))
    g = np.zeros((3, 0), np.int64)
    tables = Tables(0, q, np.zeros((3, 0)), g, np.zeros((3, 0, 5), np.int64), q, 0.0, 0.0, ap)
    return [
        (list_objects, (b2, b2, i1, i1, i1, i1)),
        (random_map, (i8, f8, f8, i8, u1, i1, b2, b2)),
        (offset_row, (i2, i8, i8)),
        (greedy_or_softmax, (f1, f8, u1, i8)),
        (argmax4_tie, (f8, f8, f8, f8, u1, i8, f1)),
        (voting._drawn, (i1, f8, i8, u1, f8, f8, f8, f8)),
        (selection._scored, (i8, f8, numba.typeof(ap), u1, f1)),
        (negotiated_w._tied, (numba.typeof(tables), i1, i8, i8, i1, i8, i8, i8, f8, i8, i8)),
        (drop_prize, (i1, i1, i8, i8, i8)),
    ]


def compile_leaves() -> float:
    """Compile (or load from numba's disk cache) the functions the engine calls out of line,
    for the argument types it calls them with; returns the seconds it took. A process that
    runs this while another compiles the engine (``modarb reproduce``: the main process,
    while a worker compiles) puts them in the cache before the compiling one reaches them,
    about halfway through, so that it loads them instead (a few seconds less). A leaf
    that process reaches first is compiled by both, with the same result."""
    import time

    t0 = time.perf_counter()
    for fn, sig in _leaf_signatures():
        fn.compile(sig)  # type: ignore[attr-defined]
    return time.perf_counter() - t0


def warm_up(
    modules: ModuleSet,
    arbitrator: str,
    world: WorldConfig | None = None,
    tau: float | None = None,
    rules: object = None,
) -> float:
    """Compile (or load from numba's disk cache) the engine by playing one short trial;
    returns the seconds it took. One kernel serves every arbitrator and rule set, so only
    the first call compiles. Long-running callers use it to say that they are compiling,
    and so that worker processes find the compiled engine on disk."""
    import time

    t0 = time.perf_counter()
    run_trials(modules, arbitrator, np.zeros(1, dtype=np.int64), world=world, tau=tau, rules=rules)
    return time.perf_counter() - t0
