"""One episode played by a :class:`~modarb.arbitration.agent.ModularAgent`, step by step."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modarb.arbitration.agent import Explanation, ModularAgent
from modarb.demos.format import DemoEpisode
from modarb.domain.render import CELL, render_rgb
from modarb.domain.rules import ACTION_NAMES, RULE_SETS
from modarb.env import DEFAULT_P_CHASE, DEFAULT_P_OBSTACLE, PredatorPrizeEnv
from modarb.modules.artifact import ModuleSet

OUTCOMES = ("success", "captured", "truncated")


MAX_RECORDS = 250_000
"""Most module-instance records of one replay: instances on the map at the start times
``max_steps + 1`` steps. Every step holds each instance's advice (about 3 KB, and the HTML
page about 90 bytes of it), so a larger replay is refused before its first step; the thesis's
9 x 9 world has about 30 instances, 30,030 records in 1000 steps."""
MAX_FRAME_PIXELS = 200_000_000
"""Most map pixels of one replay's frames, ``(size * cell + 1)**2 * (max_steps + 1)``
(a 9 x 9 world: 47,089 a frame, so 4,246 steps; 100 x 100: 5,764,801, so 33 steps). Frames
are drawn when a file is written, never held, but a GIF's encoder holds every frame of it,
so a larger replay is refused before its first step."""


@dataclass(frozen=True)
class ReplayStep:
    """The world after ``step`` steps and the decision the agent took there."""

    step: int
    """Steps taken before this frame (0: the start)."""
    world: tuple[np.ndarray, np.ndarray, np.ndarray]
    """Copies of the env's ``(state, prize, obstacle)`` arrays at this step
    (:attr:`~modarb.env.PredatorPrizeEnv.trial_arrays`): what :attr:`frame` is drawn from,
    a few hundred bytes where a frame takes three a pixel."""
    reward: float
    """Reward summed over steps ``1 .. step`` (0 at the start)."""
    collected: int
    """Prizes collected so far."""
    explanation: Explanation | None
    """:meth:`ModularAgent.explain` of the decision taken from this frame (its ``action`` is
    the action taken); ``None`` at the last frame, where the episode has ended."""

    @property
    def frame(self) -> np.ndarray:
        """``uint8 (m*cell + 1, m*cell + 1, 3)``: the env's ``rgb_array`` render at this step,
        drawn when asked (a replay holds no frames)."""
        return render_rgb(*self.world)

    @property
    def action(self) -> int | None:
        """The action taken from this frame (0 Up, 1 Down, 2 Left, 3 Right), if any."""
        return None if self.explanation is None else self.explanation.action

    @property
    def action_name(self) -> str | None:
        return None if self.explanation is None else ACTION_NAMES[self.explanation.action]


@dataclass(frozen=True)
class Episode:
    """A recorded episode: ``steps[t]`` is the world after ``t`` steps (``len(steps) ==
    n_steps + 1``), and the settings it was played with."""

    steps: tuple[ReplayStep, ...]
    arbitrator: str
    tau: float
    seed: int
    rules: str
    size: int
    p_obstacle: float
    p_chase: float
    max_steps: int
    layout: str | None
    n_prizes: int
    outcome: str
    """``"success"`` (every prize collected), ``"captured"`` or ``"truncated"``."""
    obstacle_hits: int
    classes: tuple[str, ...]
    """The module classes' names, in the modules' order."""
    cell: int = CELL
    """Side of one grid cell in the frames, in pixels (cell ``(r, c)`` spans pixels
    ``r*cell + 1 .. (r+1)*cell`` down and ``c*cell + 1 .. (c+1)*cell`` across)."""

    @property
    def n_steps(self) -> int:
        """Steps played."""
        return len(self.steps) - 1

    @property
    def total_reward(self) -> float:
        return self.steps[-1].reward

    def title(self) -> str:
        """One line naming the episode: arbitrator, seed, world and outcome."""
        where = (
            "fixed layout"
            if self.layout is not None
            else (f"p_obstacle {self.p_obstacle:g}, p_chase {self.p_chase:g}")
        )
        tau = "" if self.tau == 0 else f" (tau {self.tau:g})"
        return (
            f"{self.arbitrator}{tau}, seed {self.seed}, {self.size} x {self.size}, {where}, "
            f"{self.rules} rules: {self.outcome} after {self.n_steps} steps, reward "
            f"{self.total_reward:+g}, prizes {self.steps[-1].collected}/{self.n_prizes}"
        )


def check_settings(
    *,
    arbitrator: str = "combination",
    seed: int = 0,
    tau: float | None = None,
    rules: str = "standard",
    size: int = 9,
    p_obstacle: float = DEFAULT_P_OBSTACLE,
    p_chase: float = DEFAULT_P_CHASE,
    max_steps: int = 1000,
    layout: str | None = None,
) -> PredatorPrizeEnv:
    """Check :func:`record_episode`'s settings without modules (``ValueError`` naming the
    field; a replay's frames within :data:`MAX_FRAME_PIXELS`) and return the env it plays
    in (its ``rgb_array`` render on)."""
    from modarb.arbitration import get_arbitrator
    from modarb.domain.rng import check_seed

    if not isinstance(rules, str) or rules not in RULE_SETS:
        raise ValueError(f"rules must be one of {', '.join(RULE_SETS)}; got {rules!r}")
    get_arbitrator(arbitrator).tau(tau)
    check_seed(seed)
    env = PredatorPrizeEnv.for_layout(
        layout,
        size=size,
        p_obstacle=p_obstacle,
        p_chase=p_chase,
        max_steps=max_steps,
        render_mode="rgb_array",
        rules=rules,
    )
    _check_pixels(env.size, max_steps)
    return env


def _world(env: PredatorPrizeEnv) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Copies of the env's ``(state, prize, obstacle)``: what a step's frame is drawn from."""
    state, prize, obstacle = env.trial_arrays
    return state.copy(), prize.copy(), obstacle.copy()


def _check_records(size: int, instances: int, max_steps: int) -> None:
    """``ValueError`` naming max_steps when a replay would exceed :data:`MAX_RECORDS`."""
    frames = max_steps + 1
    if instances * frames > MAX_RECORDS:
        raise ValueError(
            f"max_steps: a replay records every module instance at every step; this {size} x "
            f"{size} map has {instances:,} instances, so at most "
            f"{max(0, MAX_RECORDS // instances - 1):,} steps fit in {MAX_RECORDS:,} records "
            f"(got {max_steps:,}); choose a smaller size, p_obstacle or max_steps"
        )


def _check_pixels(size: int, max_steps: int) -> None:
    """``ValueError`` naming max_steps when a replay would exceed :data:`MAX_FRAME_PIXELS`."""
    pixels = (size * CELL + 1) ** 2
    if pixels * (max_steps + 1) > MAX_FRAME_PIXELS:
        raise ValueError(
            f"max_steps: a {size} x {size} replay's frames have {pixels:,} pixels each, so at "
            f"most {max(0, MAX_FRAME_PIXELS // pixels - 1):,} steps fit in "
            f"{MAX_FRAME_PIXELS:,} pixels (got {max_steps:,}); choose a smaller size or max_steps"
        )


def record_episode(
    modules: ModuleSet,
    *,
    arbitrator: str = "combination",
    seed: int = 0,
    tau: float | None = None,
    rules: str = "standard",
    size: int = 9,
    p_obstacle: float = DEFAULT_P_OBSTACLE,
    p_chase: float = DEFAULT_P_CHASE,
    max_steps: int = 1000,
    layout: str | None = None,
) -> Episode:
    """Play one episode of ``modarb/PredatorPrize-v0`` and record every step.

    The env is reset with ``seed`` (and ``layout``, a text map, when given; its size then
    replaces ``size``) and the agent is seeded with ``seed`` too, so the episode is the one
    ``modarb play --seed`` shows and the rollout engine's trial ``seed``. ``rules`` names a
    rule set (``"standard"`` or ``"original"``) for both the world and the agent. Bad
    settings raise ``ValueError`` before anything is played, as does a replay larger than
    :data:`MAX_RECORDS` or :data:`MAX_FRAME_PIXELS` allow.

    Example
        >>> import modarb
        >>> from modarb.replay import record_episode
        >>> ep = record_episode(modarb.train_modules(size=5, episodes=2), size=5, max_steps=5)
        >>> len(ep.steps) == ep.n_steps + 1, ep.steps[0].frame.shape
        (True, (121, 121, 3))
    """
    env = check_settings(
        arbitrator=arbitrator,
        seed=seed,
        tau=tau,
        rules=rules,
        size=size,
        p_obstacle=p_obstacle,
        p_chase=p_chase,
        max_steps=max_steps,
        layout=layout,
    )
    agent = ModularAgent(modules, arbitrator=arbitrator, seed=seed, tau=tau, rules=rules)
    obs, info = env.reset(seed=seed, options={"layout": layout} if layout is not None else None)

    steps: list[ReplayStep] = []
    total = 0.0
    while True:
        explanation = agent.explain(obs)
        if not steps:
            _check_records(env.size, len(explanation.instances), max_steps)
        action = agent.act(obs)
        if action != explanation.action:  # explain's contract: it predicts the next act
            raise RuntimeError(
                f"agent chose {action} where its explanation said {explanation.action}"
            )
        steps.append(ReplayStep(len(steps), _world(env), total, info["collected"], explanation))
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        if terminated or truncated:
            break
    steps.append(ReplayStep(len(steps), _world(env), total, info["collected"], None))
    outcome = "success" if info["success"] else ("captured" if info["captured"] else "truncated")
    return Episode(
        steps=tuple(steps),
        arbitrator=agent.arbitrator.name,
        tau=agent.tau,
        seed=seed,
        rules=rules,
        size=env.size,
        p_obstacle=env.config.p_obstacle,
        p_chase=env.config.p_chase,
        max_steps=max_steps,
        layout=layout,
        n_prizes=info["n_prizes"],
        outcome=outcome,
        obstacle_hits=info["obstacle_hits"],
        classes=tuple(modules.names),
    )


def episode_from_demos(
    episode: DemoEpisode,
    modules: ModuleSet | None = None,
    advice: str | None = None,
) -> Episode:
    """A recorded episode (:class:`~modarb.demos.format.DemoEpisode`) as a replay: its
    actions are played again in the env from its seed (and layout), and every step is
    checked against the recording (``DemosError`` at the first difference). With
    ``modules``, each frame also shows what arbitrator ``advice`` (default: the recorded
    arbitrator if it is one, else combination; with the episode's class weights) argues in
    that state; the action shown is always the recorded one."""
    from dataclasses import replace

    from modarb.arbitration import ARBITRATORS
    from modarb.demos.format import DemosError

    s = episode.settings
    w = s.world
    rules = w.rules.name if w.rules.name in RULE_SETS else "standard"
    env = PredatorPrizeEnv.for_layout(
        s.layout, size=w.size, p_prize=w.p_prize, p_obstacle=w.p_obstacle, p_chase=w.p_chase,
        max_steps=w.max_steps, r_prize=w.r_prize, r_obstacle=w.r_obstacle,
        r_predator=w.r_predator, render_mode="rgb_array", rules=w.rules,
    )  # fmt: skip
    _check_pixels(env.size, episode.n_steps)
    agent = None
    if modules is not None:
        name = advice or (s.policy if s.policy in ARBITRATORS else "combination")
        cw = s.class_weights if name == s.policy else None
        agent = ModularAgent(modules, arbitrator=name, seed=s.agent_seed or s.seed,
                             tau=s.tau if name == s.policy else None, rules=rules,
                             class_weights=cw)  # fmt: skip
    obs, info = env.reset(seed=s.seed, options={"layout": s.layout} if s.layout else None)
    steps: list[ReplayStep] = []
    total = 0.0
    for t in range(episode.n_steps):
        state = env.trial_arrays[0]
        if (int(state[0]), int(state[1]), int(state[2]), int(state[3])) != (
            *map(int, episode.agent[t]), *map(int, episode.predator[t])
        ):
            raise DemosError(f"recorded episode differs from its replay at step {t}")
        action = int(episode.action[t])
        who = episode.actor[t]
        if agent is not None:
            e = agent.explain(obs)
            if t == 0:
                _check_records(env.size, len(e.instances), episode.n_steps)
            agent.act(obs)
            said = ACTION_NAMES[e.action]
            if who == e.arbitrator:
                reason = f"recorded {ACTION_NAMES[action]}; {e.reason}"
            else:
                reason = f"{who} chose {ACTION_NAMES[action]}; {e.arbitrator} would choose {said}: {e.reason}"
            e = replace(e, action=action, reason=reason)
        else:
            e = Explanation(who, float(s.tau or 0.0), (int(state[0]), int(state[1])), (),
                            np.zeros(4), "", action, f"{who} chose {ACTION_NAMES[action]}")  # fmt: skip
        steps.append(ReplayStep(t, _world(env), total, info["collected"], e))
        obs, reward, terminated, truncated, info = env.step(action)
        if reward != episode.reward[t]:
            raise DemosError(f"recorded episode differs from its replay in reward at step {t}")
        total += reward
        if (terminated or truncated) and t < episode.n_steps - 1:
            raise DemosError(f"recorded episode ends at step {t + 1} in its replay")
    steps.append(ReplayStep(len(steps), _world(env), total, info["collected"], None))
    outcome = "success" if info["success"] else ("captured" if info["captured"] else "truncated")
    if outcome != episode.outcome:
        raise DemosError(f"recorded episode ends {episode.outcome}, its replay {outcome}")
    return Episode(
        steps=tuple(steps),
        arbitrator=s.policy,
        tau=float(s.tau or 0.0),
        seed=s.seed,
        rules=rules if w.rules.name in RULE_SETS else "custom",
        size=w.size,
        p_obstacle=w.p_obstacle,
        p_chase=w.p_chase,
        max_steps=w.max_steps,
        layout=s.layout,
        n_prizes=info["n_prizes"],
        outcome=outcome,
        obstacle_hits=info["obstacle_hits"],
        classes=tuple(modules.names) if modules is not None else (),
    )
