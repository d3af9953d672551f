"""Learning inside the full task, under an arbitrator: on-policy refinement and W-learning.

Modules are trained alone, each assuming it controls the next action. Inside the task an
arbitrator decides, so a module's Q-values are those of a policy it does not follow (the
"illusion of control"; Russell and Zimdars 2003). Two learners here play whole episodes of
the task with the rules of :mod:`modarb.domain.rules` and learn from what happened:

:func:`refine`
    continues every module class's SARSA updates with the target computed on the
    arbitrator's *actual* next action (local SARSA, as in Russell and Zimdars's proof for
    the sum arbitrator, and Sprague and Ballard's GM-Sarsa):
    ``Q_i(x_i, a) += alpha * (r_i + gamma_i * Q_i(y_i, a') - Q_i(x_i, a))`` for every
    instance ``i``, where ``a`` and ``a'`` are the actions the arbitrator took at this step
    and the next one. Instances of one class share its table.
:func:`learn_w`
    learns Humphrys's W values for the ``w-learning`` arbitrator, choosing actions by the
    current W as that arbitrator does (see :mod:`modarb.arbitration.w_learning`).

Per instance, contact is what the step's outcome reports for its plane (a prize collected on
its cell, the agent ending a step on an obstacle's cell, the capture) and its class says the
rest: contact pays the class's ``reward`` and ends the module's episode when the class is
``terminal`` (the thesis's classes: prize and predator end, obstacle never does).
The last step of a trial that was cut short (all prizes collected, or the step cap) gives
no update to the instances it did not end, for lack of a next action.

Episodes run one after another (learning is sequential) on random maps; episode ``e`` draws
its map and predator from stream ``STREAM_WORLD`` of its seed and the arbitrator from
``STREAM_AGENT``, its seed being ``SeedSequence(entropy=seed, spawn_key=(7, e))`` (disjoint
from a sweep's trial seeds, which have three-part spawn keys). ``p_obstacle`` and
``p_chase`` of each episode are drawn from the given grids. Results depend on the seed only.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import InitVar, asdict, dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from modarb.arbitration import (
    ARBITRATORS,
    COMBINATION,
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
from modarb.arbitration.rules import AGENT_RULES, ArbParams
from modarb.domain.config import (
    THESIS_P_CHASE,
    THESIS_P_OBSTACLE,
    WorldConfig,
    check_int,
    check_probability,
)
from modarb.domain.rng import STREAM_AGENT, STREAM_WORLD, check_seed, spawn_seeds, stream_state
from modarb.domain.rules import (
    AC,
    AR,
    F_CAPTURED,
    F_COLLECTED,
    F_DONE,
    F_SUCCESS,
    N_ACTIONS,
    N_PREDATOR_ACTIONS,
    N_STATE,
    PC,
    PR,
    STEPS,
    random_start,
    start_trial,
    step,
    trial_params,
)
from modarb.engine.rollout import Batch, drop_prize, kernel_world, list_objects, thesis_classes
from modarb.modules.artifact import ModuleSet
from modarb.modules.relstate import index_lut, offset_row

MODE_REFINE, MODE_LEARN_W = 0, 1
W_STD, W_MAX_Q, W_LEARNED = 0, 1, 2
_WEIGHT_CODE = {"std": W_STD, "max_q": W_MAX_Q, "learned_w": W_LEARNED}
# Instance kinds (module classes) in the engine's canonical instance order; not the reward
# component indices C_* of modarb.domain.rules.
K_OBSTACLE, K_PREDATOR, K_PRIZE = 0, 1, 2
_SPAWN = 7


MAX_INTASK_EPISODES = 10_000_000
"""Most episodes of one in-task learning run: its seeds and per-episode statistics take
32 bytes an episode and its seeds are derived one by one in Python (hundreds of MB and
tens of seconds at the limit; the default is 3000), so more are refused before anything is
allocated. The learner plays them in chunks of at most 500, between which Ctrl-C reaches
it."""


INTASK_MAX_STEPS = 300
"""Step cap of a learning episode in the default in-task world (shorter than the thesis's
1000 to spend the budget on more maps; escape loops under a chasing predator rarely teach
anything after it)."""


def default_world(size: int) -> WorldConfig:
    """The in-task learners' world when a config gives none: the thesis's world of side
    ``size`` (the modules' size), its episodes capped at :data:`INTASK_MAX_STEPS`."""
    return WorldConfig(size=size, max_steps=INTASK_MAX_STEPS)


@dataclass(frozen=True)
class InTaskConfig:
    """Options of :func:`refine` and :func:`learn_w` (recorded in the modules' history)."""

    episodes: int = 3000
    """Task episodes to play (each on a fresh random map)."""
    alpha: float = 0.05
    """Step size. Refinement: constant. W-learning: ``max(1/n, alpha)`` with n the visits
    of the (class, relative state) being updated, so early W values are sample means."""
    p_obstacle: tuple[float, ...] = THESIS_P_OBSTACLE
    """p_obstacle of each episode, drawn uniformly from these values (thesis grid)."""
    p_chase: tuple[float, ...] = THESIS_P_CHASE
    """p_chase of each episode, drawn uniformly from these values (thesis grid)."""
    seed: int = 0
    """Root seed of the episodes."""
    world: WorldConfig | None = None
    """The world the episodes play: its size, p_prize, rewards, rules and step cap
    (``max_steps``); each episode's p_obstacle and p_chase come from the grids above
    instead of the world's. None: :func:`default_world` at the modules' size (the thesis's
    world, episodes capped at :data:`INTASK_MAX_STEPS`, 300 steps)."""
    max_steps: InitVar[int | None] = None
    """Removed: the step cap is the world's ``max_steps``; giving it is a ``ValueError``
    that says so (the cap was once a field of its own beside the world's)."""

    def __post_init__(self, max_steps: int | None = None) -> None:
        if max_steps is not None:
            raise ValueError(
                "max_steps is the world's step cap: pass InTaskConfig(world=WorldConfig("
                f"size=..., max_steps={max_steps!r})); without a world the episodes play "
                f"the thesis's world at the modules' size, capped at {INTASK_MAX_STEPS} steps"
            )
        object.__setattr__(
            self, "episodes", check_int(self.episodes, "episodes", 1, MAX_INTASK_EPISODES)
        )
        a = check_probability(self.alpha, "alpha")
        if a <= 0.0:
            raise ValueError(f"alpha must be a number in (0, 1], got {a!r}")
        object.__setattr__(self, "alpha", a)
        for name in ("p_obstacle", "p_chase"):
            values = getattr(self, name)
            if isinstance(values, int | float):
                values = (values,)
            values = tuple(check_probability(v, name) for v in values)
            if not values:
                raise ValueError(f"{name} must hold at least one value")
            object.__setattr__(self, name, values)
        object.__setattr__(self, "seed", check_seed(self.seed))
        if self.world is not None:
            object.__setattr__(self, "world", WorldConfig.from_dict(self.world))

    def world_for(self, modules: ModuleSet) -> WorldConfig:
        """The world the episodes play for ``modules``: :attr:`world`, or
        :func:`default_world` at the modules' size."""
        return self.world if self.world is not None else default_world(modules.size)

    def to_dict(self) -> dict:
        """The options as JSON values; ``world`` only when one is given."""
        d = asdict(self)
        d["p_obstacle"] = list(self.p_obstacle)
        d["p_chase"] = list(self.p_chase)
        if self.world is None:
            del d["world"]
        else:
            d["world"] = self.world.to_dict()
        return d


class Learner(NamedTuple):
    """What :func:`_in_task` runs: the arbitrator, the learner and their settings."""

    kind: int
    """The arbitrator's engine id (of the registry)."""
    mode: int
    """MODE_REFINE or MODE_LEARN_W."""
    wkind: int
    """The strengths the arbitrator reads: W_STD, W_MAX_Q or W_LEARNED."""
    ap: ArbParams
    tau: float
    alpha: float


class Classes(NamedTuple):
    """The obstacle, predator and prize classes' tables, learned in place, and constants."""

    qs: tuple
    """Their Q tables (``float64[S, N_ACTIONS]`` each)."""
    ws: tuple
    """Their W tables (``float64[S]``; ``[1]`` where unused)."""
    visits: tuple
    """Their W visit counts (``int64[S]``)."""
    reward: np.ndarray
    gamma: np.ndarray
    terminal: np.ndarray


@njit(cache=True)
def _choose(kind, q, w, n, tau, rng, trace, ap, order) -> int:
    """``choose`` of the built-in engine code ``kind`` (an engine id of the registry)."""
    if kind == COMBINATION:
        return combination.choose(q, w, n, tau, rng, trace, ap, order)
    if kind == SELECTION:
        return selection.choose(q, w, n, tau, rng, trace, ap, order)
    if kind == VOTING:
        return voting.choose(q, w, n, tau, rng, trace, ap, order)
    return negotiated_w.choose(q, w, n, tau, rng, trace, ap, order)


@njit(cache=True, inline="always")
def _strength(wkind: int, q: np.ndarray, wtab: np.ndarray, row: int) -> float:
    if wkind == W_LEARNED:
        return wtab[row]
    if wkind == W_MAX_Q:
        best = q[row, 0]
        for b in range(1, 4):
            if q[row, b] > best:
                best = q[row, b]
        return best
    mean = 0.25 * (q[row, 0] + q[row, 1] + q[row, 2] + q[row, 3])
    var = 0.0
    for b in range(4):
        var += (q[row, b] - mean) ** 2
    return np.sqrt(0.25 * var)


@njit(cache=True, inline="always")
def w_loss(q_x: np.ndarray, r: float, gamma: float, q_y: np.ndarray, end: bool) -> float:
    """What an instance lost by not being obeyed (Humphrys): ``max_a Q(x, a)`` minus the
    one-step return ``r + gamma * max_b Q(y, b)`` it got instead (``0`` future at ``end``)."""
    best_x = q_x[0]
    best_y = q_y[0]
    for b in range(1, 4):
        if q_x[b] > best_x:
            best_x = q_x[b]
        if q_y[b] > best_y:
            best_y = q_y[b]
    return best_x - (r + (0.0 if end else gamma * best_y))


@njit(cache=True, inline="always")
def w_update(w: np.ndarray, visits: np.ndarray, row: int, loss: float, alpha: float) -> None:
    """``W[row] += max(1/n, alpha) * (loss - W[row])``, ``n`` counting this visit."""
    visits[row] += 1
    size = max(1.0 / visits[row], alpha)
    w[row] += size * (loss - w[row])


@njit(cache=True)
def _gather(state, obs_r, obs_c, n_obs, prize_r, prize_c, n_prize, m, lut, cls, rows, pos):
    """Instances in canonical order: class, table row and object cell of each; returns n."""
    ar = state[AR]
    ac = state[AC]
    n = 0
    for j in range(n_obs):
        cls[n] = K_OBSTACLE
        rows[n] = offset_row(lut, obs_r[j] - ar, obs_c[j] - ac)
        pos[n, 0] = obs_r[j]
        pos[n, 1] = obs_c[j]
        n += 1
    cls[n] = K_PREDATOR
    rows[n] = offset_row(lut, state[PR] - ar, state[PC] - ac)
    pos[n, 0] = state[PR]
    pos[n, 1] = state[PC]
    n += 1
    for i in range(n_prize):
        cls[n] = K_PRIZE
        rows[n] = offset_row(lut, prize_r[i] - ar, prize_c[i] - ac)
        pos[n, 0] = prize_r[i]
        pos[n, 1] = prize_c[i]
        n += 1
    return n


@njit(cache=True)
def _in_task(learner, batch, world, start, classes, stats):
    """Play the episodes of ``batch`` (a :class:`~modarb.engine.rollout.Batch`) in ``world``
    (a :class:`~modarb.engine.rollout.World`; every class seen) from ``start`` (a
    :class:`~modarb.domain.rules.StartMap`), updating ``classes.qs``
    (refine) or ``classes.ws`` (learn W) in place, as ``learner`` says (a :class:`Learner`).
    ``stats[e]`` receives (success, steps, cum_reward).
    """
    kind, mode, wkind, ap, tau, alpha = learner
    qs, ws, visits, class_reward, class_gamma, class_terminal = classes
    seeds = batch.seeds
    m = world.m
    lut = world.lut
    cells = m * m
    nmax = cells + 1
    state = np.zeros(N_STATE, dtype=np.int64)
    prize = np.zeros((m, m), dtype=np.uint8)
    obstacle = np.zeros((m, m), dtype=np.uint8)
    obs_r = np.empty(cells, dtype=np.int64)
    obs_c = np.empty(cells, dtype=np.int64)
    prize_r = np.empty(cells, dtype=np.int64)
    prize_c = np.empty(cells, dtype=np.int64)
    cls = np.empty(nmax, dtype=np.int64)
    rows = np.empty(nmax, dtype=np.int64)
    pos = np.empty((nmax, 2), dtype=np.int64)
    q = np.empty((nmax, N_ACTIONS))
    w = np.empty(nmax)
    trace = np.empty(nmax + N_ACTIONS)
    # The previous step's transitions awaiting the next action (refinement).
    p_cls = np.empty(nmax, dtype=np.int64)
    p_x = np.empty(nmax, dtype=np.int64)
    p_y = np.empty(nmax, dtype=np.int64)
    p_r = np.empty(nmax)
    p_end = np.empty(nmax, dtype=np.bool_)
    comp = np.zeros(3)
    scratch = np.zeros(N_PREDATOR_ACTIONS)
    order = np.arange(nmax)  # the selection 'last' tie is not used here (standard rules)
    for e in range(seeds.shape[0]):
        wrng = np.empty(1, dtype=np.uint64)
        wrng[0] = stream_state(seeds[e], STREAM_WORLD)
        arng = np.empty(1, dtype=np.uint64)
        arng[0] = stream_state(seeds[e], STREAM_AGENT)
        start_trial(start, m, world.p_prize, batch.p_obstacle[e], world.map_draw, wrng, state,
                    prize, obstacle)  # fmt: skip
        params = trial_params(world.params, batch.p_chase[e])
        n_obs, n_prize = list_objects(prize, obstacle, obs_r, obs_c, prize_r, prize_c)
        n_pending = 0
        cum = 0.0
        flags = 0
        prev_a = 0
        while True:
            n = _gather(
                state, obs_r, obs_c, n_obs, prize_r, prize_c, n_prize, m, lut, cls, rows, pos
            )
            for i in range(n):
                t = qs[cls[i]]
                for b in range(N_ACTIONS):
                    q[i, b] = t[rows[i], b]
                w[i] = _strength(wkind, t, ws[cls[i]], rows[i])
            a = _choose(kind, q, w, n, tau, arng, trace, ap, order[:n])
            if mode == MODE_REFINE:
                for k in range(n_pending):
                    t = qs[p_cls[k]]
                    target = p_r[k]
                    if not p_end[k]:
                        target += class_gamma[p_cls[k]] * t[p_y[k], a]
                    t[p_x[k], prev_a] += alpha * (target - t[p_x[k], prev_a])
            flags = step(state, prize, obstacle, a, params, wrng, comp, scratch)
            cum += comp[0] + comp[1] + comp[2]
            nar = state[AR]
            nac = state[AC]
            captured = (flags & F_CAPTURED) != 0
            winner = -1
            if mode == MODE_LEARN_W:
                for i in range(n):
                    if trace[i] >= 0.0:
                        winner = i
            n_pending = 0
            for i in range(n):
                c = cls[i]
                # Contact as the step's outcome reports it for the instance's plane: the
                # agent on the obstacle's cell, the capture, the prize collected on its cell.
                # The class says what contact pays and whether it ends the module's episode.
                if c == K_OBSTACLE:
                    contact = pos[i, 0] == nar and pos[i, 1] == nac
                    yr = pos[i, 0]
                    yc = pos[i, 1]
                elif c == K_PREDATOR:
                    contact = captured
                    yr = state[PR]
                    yc = state[PC]
                else:
                    contact = (flags & F_COLLECTED) != 0 and pos[i, 0] == nar and pos[i, 1] == nac
                    yr = pos[i, 0]
                    yc = pos[i, 1]
                r_i = class_reward[c] if contact else 0.0
                end = contact and class_terminal[c]
                y = offset_row(lut, yr - nar, yc - nac)
                if mode == MODE_LEARN_W:
                    if i != winner:
                        t = qs[c]
                        d = w_loss(t[rows[i]], r_i, class_gamma[c], t[y], end)
                        w_update(ws[c], visits[c], rows[i], d, alpha)
                elif end or (flags & F_DONE) == 0:
                    p_cls[n_pending] = c
                    p_x[n_pending] = rows[i]
                    p_y[n_pending] = y
                    p_r[n_pending] = r_i
                    p_end[n_pending] = end
                    n_pending += 1
            prev_a = a
            if flags & F_COLLECTED:
                n_prize = drop_prize(prize_r, prize_c, n_prize, nar, nac)
            if flags & F_DONE:
                break
        if mode == MODE_REFINE:
            # The trial ended: only instances whose module episode ended learn (target r).
            for k in range(n_pending):
                t = qs[p_cls[k]]
                t[p_x[k], prev_a] += alpha * (p_r[k] - t[p_x[k], prev_a])
        stats[e, 0] = 1.0 if flags & F_SUCCESS else 0.0
        stats[e, 1] = state[STEPS]
        stats[e, 2] = cum


@dataclass(frozen=True)
class InTaskResult:
    """What a learner produced: the new module set and per-episode statistics."""

    modules: ModuleSet
    success: np.ndarray  # bool[episodes]
    steps: np.ndarray  # int64[episodes]
    cum_reward: np.ndarray  # float64[episodes]
    seconds: float

    @property
    def env_steps(self) -> int:
        return int(self.steps.sum())


def _episode_settings(config: InTaskConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    e = config.episodes
    seeds = np.array([spawn_seeds(config.seed, (_SPAWN, k))[0] for k in range(e)], np.int64)
    gen = np.random.default_rng(np.random.SeedSequence(entropy=config.seed, spawn_key=(_SPAWN,)))
    po = np.asarray(config.p_obstacle)[gen.integers(0, len(config.p_obstacle), e)]
    pc = np.asarray(config.p_chase)[gen.integers(0, len(config.p_chase), e)]
    return seeds, np.ascontiguousarray(po, dtype=np.float64), np.ascontiguousarray(pc, float)


def _run(
    modules: ModuleSet,
    arbitrator: str,
    mode: int,
    config: InTaskConfig,
    tau: float | None,
    progress: Callable[[int, int], None] | None,
) -> tuple[dict, dict, np.ndarray, float]:
    if not isinstance(modules, ModuleSet):
        raise ValueError(f"modules must be a ModuleSet, got {type(modules).__name__}")
    world = config.world_for(modules)
    arb = get_arbitrator(arbitrator)
    _check_builtin(arb)
    t = arb.tau(tau)
    names = thesis_classes(modules)
    for value in config.p_obstacle:
        world.check_p_obstacle(value)
    world.require_random_maps()
    lut = index_lut(world.size, modules.size, "clip")
    rows = modules.tables[names[0]].shape[0]
    qs = {n: np.array(modules.tables[n]) for n in names}
    if mode == MODE_LEARN_W:
        ws = {n: np.zeros(rows) for n in names}
    elif arb.weight_kind == "learned_w":
        ws = {n: np.array(arb.weights(modules, n)) for n in names}
    else:
        ws = {n: np.zeros(1) for n in names}
    visits = tuple(np.zeros(rows, dtype=np.int64) for _ in names)
    reward = np.array([modules.by_name(n).reward for n in names])
    gamma = np.array([modules.by_name(n).gamma for n in names])
    terminal = np.array([modules.by_name(n).terminal for n in names])
    seeds, po, pc = _episode_settings(config)
    stats = np.zeros((config.episodes, 3))
    wkind = W_LEARNED if mode == MODE_LEARN_W else _WEIGHT_CODE[arb.weight_kind]
    learner = Learner(arb.kind, mode, wkind, AGENT_RULES["standard"].params(), t, config.alpha)
    vision = np.full(3, world.size, dtype=np.int64)  # every class sees everything
    kw = kernel_world(world, vision, lut)
    classes = Classes(
        tuple(qs[n] for n in names),
        tuple(ws[n] for n in names),
        visits,
        reward,
        gamma,
        terminal,
    )
    start = random_start()
    # Compile (or load) first, on no episodes, so that the timing is the learning's alone.
    _in_task(learner, Batch(seeds[:0], po[:0], pc[:0]), kw, start, classes, stats[:0])
    t0 = time.perf_counter()
    chunk = max(1, min(500, config.episodes // 20 or 1))
    for lo in range(0, config.episodes, chunk):
        hi = min(lo + chunk, config.episodes)
        batch = Batch(seeds[lo:hi], po[lo:hi], pc[lo:hi])
        _in_task(learner, batch, kw, start, classes, stats[lo:hi])
        if progress is not None:
            progress(hi, config.episodes)
    return qs, ws, stats, time.perf_counter() - t0


def _check_builtin(arb: Arbitrator) -> None:
    if arb.kind == PLUGIN:
        raise ValueError(
            f"arbitrator {arb.name!r} is a user arbitrator; in-task learning (refine, wlearn) "
            f"runs the built-in ones: {', '.join(n for n, a in ARBITRATORS.items() if a.builtin)}"
        )


def check_refinable(modules: ModuleSet, arbitrator: str) -> None:
    """Raise ``ValueError`` unless the modules can be refined under ``arbitrator``."""
    arb = get_arbitrator(arbitrator)
    _check_builtin(arb)
    if arb.weight_kind == "learned_w":
        raise ValueError(
            f"{arb.name!r} cannot be refined: its W was learned on the unrefined Q tables and "
            f"refinement would drop it; refine under another arbitrator, then run 'modarb wlearn'"
        )
    thesis_classes(modules)


def _config(config: InTaskConfig | None, world: object) -> InTaskConfig:
    """``config`` (default: :class:`InTaskConfig`'s); ``world``, the learners' earlier
    argument, is refused: the world is the config's, where its ``max_steps`` caps the
    episodes (it once gave the world beside a cap of the config's own)."""
    if world is not None:
        raise ValueError(
            "world belongs to the config: pass InTaskConfig(world=...), whose max_steps caps "
            "the episodes"
        )
    if config is not None and not isinstance(config, InTaskConfig):
        raise ValueError(f"config must be an InTaskConfig, got {type(config).__name__}")
    return config or InTaskConfig()


def _record(
    step: str, config: InTaskConfig, modules: ModuleSet, stats: np.ndarray, **extra: object
) -> dict:
    """The history record of a learner's run: ``extra``, its options and the world it
    played: ``world_size`` and ``max_steps`` always (as records have held them from the
    start, so that a default run's record, and with it the file's checksum, is unchanged),
    and the whole world (:meth:`~modarb.domain.config.WorldConfig.to_dict`) as ``world``
    when it differs in more than these two from the thesis's; :func:`recorded_world` reads
    it back."""
    world = config.world_for(modules)
    options = config.to_dict()
    options.pop("world", None)
    record = {
        "step": step,
        **extra,
        "world_size": world.size,
        **options,
        "max_steps": world.max_steps,
        "env_steps": int(stats[:, 1].sum()),
    }
    if world != WorldConfig(size=world.size, max_steps=world.max_steps):
        record["world"] = world.to_dict()
    return record


def recorded_world(record: dict) -> WorldConfig:
    """The world an in-task record's episodes played (a record of :func:`refine` or
    :func:`learn_w`, old or new): its ``world``, else the thesis's world of its
    ``world_size`` and ``max_steps``."""
    if record.get("world") is not None:
        return WorldConfig.from_dict(record["world"], "history world")
    return WorldConfig(size=record["world_size"], max_steps=record["max_steps"])


def refine(
    modules: ModuleSet,
    arbitrator: str,
    config: InTaskConfig | None = None,
    world: None = None,
    tau: float | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> InTaskResult:
    """Refine every class's Q table by local SARSA inside the task under ``arbitrator``.

    ``config.world`` gives size, p_prize, rewards, rules and the step cap (default: the
    thesis world at the modules' size, :func:`default_world`); ``world`` must be left out
    (it is the config's). The result's module set has the new tables (learned W, if any, is
    dropped: it was learned on the old tables) and a history record of the refinement,
    which holds the world played (:func:`recorded_world` reads it).
    """
    if not isinstance(modules, ModuleSet):
        raise ValueError(f"modules must be a ModuleSet, got {type(modules).__name__}")
    config = _config(config, world)
    check_refinable(modules, arbitrator)
    qs, _, stats, secs = _run(modules, arbitrator, MODE_REFINE, config, tau, progress)
    record = _record(
        "refine", config, modules, stats, arbitrator=arbitrator,
        tau=get_arbitrator(arbitrator).tau(tau),
    )  # fmt: skip
    return InTaskResult(
        modules.evolve(tables=qs, record=record),
        stats[:, 0].astype(bool),
        stats[:, 1].astype(np.int64),
        stats[:, 2].copy(),
        secs,
    )


def learn_w(
    modules: ModuleSet,
    config: InTaskConfig | None = None,
    world: None = None,
    progress: Callable[[int, int], None] | None = None,
) -> InTaskResult:
    """Learn W-learning's W values in the task (Q tables unchanged); see
    :mod:`modarb.arbitration.w_learning`. W starts at 0 for every state, so early winners
    are drawn uniformly: the exploration W-learning needs comes from its own ties. The world
    is ``config.world`` (as :func:`refine`'s); the history record holds it."""
    if not isinstance(modules, ModuleSet):
        raise ValueError(f"modules must be a ModuleSet, got {type(modules).__name__}")
    config = _config(config, world)
    _, ws, stats, secs = _run(modules, "w-learning", MODE_LEARN_W, config, None, progress)
    return InTaskResult(
        modules.evolve(learned_w=ws, record=_record("wlearn", config, modules, stats)),
        stats[:, 0].astype(bool),
        stats[:, 1].astype(np.int64),
        stats[:, 2].copy(),
        secs,
    )
