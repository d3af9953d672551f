"""One person's session: a sequence of episodes stepped by the rules core, advice on
demand, recorded decisions and a scoreboard against every arbitrator on the same maps.

The session knows nothing of HTTP: :mod:`modarb.play.server` turns requests into calls of
:meth:`PlaySession.move`, :meth:`~PlaySession.hand`, :meth:`~PlaySession.show_advice` and
:meth:`~PlaySession.next_episode`, each returning :meth:`~PlaySession.state`, the JSON the
page draws. Every call holds the session's lock, so requests from several connections
step the env one at a time.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from modarb.arbitration import ARBITRATORS, get_arbitrator
from modarb.arbitration.agent import ModularAgent
from modarb.demos import DemoWriter, RecordDemos
from modarb.domain.rng import MAX_SEED, check_seed
from modarb.domain.rules import ACTION_NAMES, RULE_SETS
from modarb.env import DEFAULT_P_CHASE, DEFAULT_P_OBSTACLE, PredatorPrizeEnv
from modarb.modules.artifact import ModuleSet, check_class_weights
from modarb.replay.page import explanation_data, frame_uri

PERSON = "person"
"""The actor of a decision a person took (an arbitrator's name when the person handed the
step to it), as the demonstrations layout records it."""
MAX_EPISODES = 10_000
HOLD_SECONDS = 1e9
"""The writer's own flush interval: never, in practice; the session flushes after each
episode and handles a failed write itself."""


class OutOfTurn(ValueError):
    """A request the session cannot take now: a move after the episode's end, the next map
    while one is being played, anything after the session has ended."""


@dataclass(frozen=True)
class PlaySettings:
    """What a session plays: ``episodes`` maps, episode ``k`` from seed ``seed + k``."""

    episodes: int = 1
    """Episodes in the session (1 to 10000)."""
    seed: int = 0
    """Seed of the first episode; episode ``k`` (from 0) is seed ``seed + k``, the map
    and predator draws of ``modarb play --seed SEED+k``."""
    size: int = 9
    """Side m of the m x m grid."""
    p_obstacle: float = DEFAULT_P_OBSTACLE
    """Obstacle probability per cell (default: the env's)."""
    p_chase: float = DEFAULT_P_CHASE
    """Probability the predator chases (default: the env's)."""
    max_steps: int = 1000
    """Step limit of an episode."""
    rules: str = "standard"
    """Rule set: ``"standard"`` or ``"original"``."""
    layout: str | None = None
    """A fixed map as layout text (every episode starts from it; the seeds then draw only
    the predator's moves)."""
    arbitrator: str = "combination"
    """The arbitrator the advice and the "let the agent move" key start with."""

    def __post_init__(self) -> None:
        if (
            isinstance(self.episodes, bool)
            or not isinstance(self.episodes, int | np.integer)
            or not 1 <= self.episodes <= MAX_EPISODES
        ):
            raise ValueError(
                f"episodes must be an integer from 1 to {MAX_EPISODES}, got {self.episodes!r}"
            )
        check_seed(self.seed)
        if self.seed + self.episodes - 1 > MAX_SEED:
            raise ValueError(
                f"seed must be at most {MAX_SEED - self.episodes + 1} for {self.episodes} episodes"
            )
        if not isinstance(self.rules, str) or self.rules not in RULE_SETS:
            raise ValueError(f"rules must be one of {', '.join(RULE_SETS)}; got {self.rules!r}")
        get_arbitrator(self.arbitrator)
        self.make_env()  # every world field checked here, naming the field

    def make_env(self) -> PredatorPrizeEnv:
        """A fresh env of these settings (``rgb_array`` render)."""
        return PredatorPrizeEnv.for_layout(
            self.layout,
            size=self.size,
            p_obstacle=self.p_obstacle,
            p_chase=self.p_chase,
            max_steps=self.max_steps,
            render_mode="rgb_array",
            rules=self.rules,
        )

    def episode_seed(self, k: int) -> int:
        return self.seed + k

    @property
    def options(self) -> dict[str, Any] | None:
        return None if self.layout is None else {"layout": self.layout}


@dataclass(frozen=True)
class Result:
    """How one episode ended for one player."""

    outcome: str
    """``"success"``, ``"captured"`` or ``"truncated"``."""
    steps: int
    reward: float
    collected: int

    def row(self) -> dict[str, Any]:
        return {"outcome": self.outcome, "steps": self.steps, "reward": self.reward,
                "collected": self.collected}  # fmt: skip


def _outcome(info: dict[str, Any]) -> str:
    return "success" if info["success"] else ("captured" if info["captured"] else "truncated")


def arbitrator_result(
    settings: PlaySettings,
    modules: ModuleSet,
    name: str,
    seed: int,
    class_weights: Mapping[str, float] | None = None,
) -> Result:
    """Episode ``seed`` of ``settings`` played by a :class:`ModularAgent` with arbitrator
    ``name`` (and ``class_weights``) seeded with ``seed`` (the rollout engine's trial
    ``seed``)."""
    env = settings.make_env()
    agent = ModularAgent(
        modules, arbitrator=name, seed=seed, rules=settings.rules, class_weights=class_weights
    )
    obs, info = env.reset(seed=seed, options=settings.options)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(agent.act(obs))
        total += reward
        if terminated or truncated:
            return Result(_outcome(info), info["steps"], total, info["collected"])


class PlaySession:
    """A person's session over :class:`PlaySettings`, advised by ``modules``.

    ``record`` (a path) records every finished episode in the demonstrations layout,
    source ``"person"``: who chose each action (the person, or the arbitrator a step was
    handed to) and whether advice was on screen. The writer is opened here, so a second
    session on the same file is refused (:class:`~modarb.demos.DemosError`) before anything
    is served. The file is rewritten (atomically) when each episode ends; if that write
    fails (a full disk), the episode is kept, :attr:`write_error` says so, and the next
    episode's end or :meth:`close` writes it again. ``arbitrators`` are the
    advisers and the scoreboard's opponents (default: every registered one, plugins
    included, that ``modules`` can drive: w-learning only with learned W values).
    ``class_weights`` (``{"prize": 1, "obstacle": 2}``) weigh the advisers' Q values
    (:meth:`~modarb.modules.artifact.ModuleSet.weighted`); they are recorded with each
    episode.
    """

    def __init__(
        self,
        settings: PlaySettings,
        modules: ModuleSet,
        record: str | Path | None = None,
        arbitrators: Sequence[str] | None = None,
        class_weights: Mapping[str, float] | None = None,
    ) -> None:
        if not isinstance(modules, ModuleSet):
            raise ValueError(f"modules must be a ModuleSet, got {type(modules).__name__}")
        self.class_weights = check_class_weights(class_weights, modules.names) or None
        self.settings = settings
        self.modules = modules
        if arbitrators is None:
            names = tuple(n for n, a in ARBITRATORS.items() if a.ready(modules))
        else:
            names = tuple(arbitrators)
        for n in (settings.arbitrator, *names):
            if not get_arbitrator(n).ready(modules):
                raise ValueError(
                    f"arbitrator {n!r} needs learned W values, and these modules have none: "
                    "run 'modarb wlearn' on the modules file first"
                )
        if settings.arbitrator not in names:
            raise ValueError(f"arbitrator {settings.arbitrator!r} is not among {', '.join(names)}")
        self.arbitrators = names
        self.classes = list(modules.names)
        self.base = settings.make_env()
        self.recorder: RecordDemos | None = None
        if record is not None:
            # The session flushes the file itself, after each episode (see _flush).
            writer = DemoWriter(record, flush_seconds=HOLD_SECONDS)
            self.recorder = RecordDemos(
                self.base,
                writer,
                source="person",
                policy=PERSON,
                agent_seed=lambda seed: seed,
                class_weights=self.class_weights,
                modules=modules.checksum,
                session=json.dumps(
                    {**asdict(settings), "class_weights": self.class_weights}, sort_keys=True
                ),
            )
        self.env = self.recorder if self.recorder is not None else self.base
        self.agents = {
            n: ModularAgent(
                modules, arbitrator=n, seed=settings.seed, rules=settings.rules,
                class_weights=self.class_weights,
            )  # fmt: skip
            for n in names
        }
        self.lock = threading.Lock()
        self.advice = False
        self.episode = -1
        self.results: list[dict[str, Any]] = []
        self.closed = False
        self.write_error: str | None = None
        # The arbitrators' games of each map, played in a thread of their own (at most one
        # map ahead of the person) so that the end of a map does not wait for them.
        self._ahead = threading.Condition()
        self._scores: dict[int, dict[str, dict[str, Any]]] = {}
        self._score_error: BaseException | None = None
        self._start(0)
        self._scorer = threading.Thread(
            target=self._play_arbitrators, name="modarb-play-scoreboard", daemon=True
        )
        self._scorer.start()

    def _play_arbitrators(self) -> None:
        """Play every map with each arbitrator, a map at most ahead of the person's."""
        try:
            for k in range(self.settings.episodes):
                with self._ahead:
                    self._ahead.wait_for(lambda k=k: self.closed or k <= self.episode + 1)
                    if self.closed:
                        return
                seed = self.settings.episode_seed(k)
                row = {
                    n: arbitrator_result(
                        self.settings, self.modules, n, seed, self.class_weights
                    ).row()
                    for n in self.arbitrators
                }
                with self._ahead:
                    self._scores[k] = row
                    self._ahead.notify_all()
        except Exception as exc:  # noqa: BLE001 (handed to the request waiting for the row)
            with self._ahead:
                self._score_error = exc
                self._ahead.notify_all()

    # -- the episode ---------------------------------------------------------------------
    def _start(self, k: int) -> None:
        seed = self.settings.episode_seed(k)
        self.episode = k
        self.obs, self.info = self.env.reset(seed=seed, options=self.settings.options)
        for agent in self.agents.values():
            agent.reset(seed)
        self.step = 0
        self.reward = 0.0
        self.done = False
        self.outcome: str | None = None
        self.handed = 0
        with self._ahead:
            self._ahead.notify_all()

    @property
    def seed(self) -> int:
        return self.settings.episode_seed(self.episode)

    @property
    def over(self) -> bool:
        """Whether every episode of the session has been played."""
        return self.done and self.episode == self.settings.episodes - 1

    def _take(self, action: int, actor: str) -> None:
        if self.closed:
            raise OutOfTurn("the session has ended")
        if self.done:
            raise OutOfTurn("the episode has ended: start the next one")
        if self.recorder is not None:
            self.recorder.note(actor=actor, advice_shown=self.advice)
        self.obs, reward, terminated, truncated, self.info = self.env.step(action)
        self.step += 1
        self.reward += reward
        if actor != PERSON:
            self.handed += 1
        if terminated or truncated:
            self.done = True
            self.outcome = _outcome(self.info)
            self._flush()
            self._score()

    def _flush(self) -> None:
        if self.recorder is None:
            return
        try:
            self.recorder.writer.flush()
        except OSError as exc:
            self.write_error = (
                f"the recording could not be written ({exc.strerror or exc}): its "
                f"{self.recorder.writer.n_episodes - self.recorder.writer.written} finished "
                "episode(s) are kept and written again when the next episode ends or the "
                "server stops"
            )
        else:
            self.write_error = None

    def _score(self) -> None:
        me = Result(self.outcome or "", self.step, self.reward, self.info["collected"])
        k = self.episode
        with self._ahead:
            self._ahead.wait_for(lambda: k in self._scores or self._score_error is not None)
            if k not in self._scores:
                error = self._score_error
                raise RuntimeError(
                    f"the arbitrators' games of map {k + 1} failed: {type(error).__name__}: {error}"
                )
            others = self._scores[k]
        self.results.append(
            {"episode": self.episode, "seed": self.seed, "n_prizes": self.info["n_prizes"],
             "person": me.row(), "handed": self.handed, "arbitrators": others}
        )  # fmt: skip

    def move(self, action: object) -> dict[str, Any]:
        """The person presses ``action`` (0 Up, 1 Down, 2 Left, 3 Right)."""
        if isinstance(action, bool) or not isinstance(action, int) or not 0 <= action < 4:
            raise ValueError(
                f"action must be an integer 0..3 (Up, Down, Left, Right), got {action!r}"
            )
        with self.lock:
            self._take(action, PERSON)
            return self._state()

    def hand(self, arbitrator: object) -> dict[str, Any]:
        """The person hands one step to ``arbitrator``: its agent acts (advancing its
        generator) and the decision is recorded as that arbitrator's."""
        if not isinstance(arbitrator, str) or arbitrator not in self.agents:
            raise ValueError(
                f"arbitrator must be one of {', '.join(self.agents)}; got {arbitrator!r}"
            )
        with self.lock:
            if self.done:
                raise OutOfTurn("the episode has ended: start the next one")
            self._take(self.agents[arbitrator].act(self.obs), arbitrator)
            return self._state()

    def show_advice(self, show: object) -> dict[str, Any]:
        """Turn the advice on or off (recorded with every following decision)."""
        if not isinstance(show, bool):
            raise ValueError(f"show must be true or false, got {show!r}")
        with self.lock:
            self.advice = show
            return self._state()

    def next_episode(self) -> dict[str, Any]:
        """Start the next map once the current episode has ended."""
        with self.lock:
            if not self.done:
                raise OutOfTurn("the episode is still being played")
            if self.over:
                raise OutOfTurn("every episode of the session has been played")
            self._start(self.episode + 1)
            return self._state()

    # -- what the page shows ---------------------------------------------------------------
    def explain(self) -> list[dict[str, Any]]:
        """What each arbitrator would do now: :meth:`ModularAgent.explain` as the replay
        page's data (:func:`~modarb.replay.page.explanation_data`), with its name."""
        out = []
        for name, agent in self.agents.items():
            rec = explanation_data(agent.explain(self.obs), self.classes)
            rec["name"] = name
            out.append(rec)
        return out

    def state(self) -> dict[str, Any]:
        with self.lock:
            return self._state()

    def _state(self) -> dict[str, Any]:
        info = self.info
        w = None if self.recorder is None else self.recorder.writer
        s: dict[str, Any] = {
            "episode": self.episode,
            "episodes": self.settings.episodes,
            "seed": self.seed,
            "step": self.step,
            "max_steps": self.base.step_limit,
            "reward": self.reward,
            "collected": info["collected"],
            "n_prizes": info["n_prizes"],
            "prizes_left": info["n_prizes"] - info["collected"],
            "done": self.done,
            "over": self.over,
            "outcome": self.outcome,
            "frame": frame_uri(self.base.render()),
            "advice_on": self.advice,
            "recorded": None if w is None else w.written - w.existing,
            "write_error": self.write_error,
            "results": self.results,
        }
        if self.advice and not self.done:
            s["advice"] = self.explain()
        return s

    def meta(self) -> dict[str, Any]:
        """What the page needs once: the board's geometry, the names, the settings."""
        frame = self.base.render()
        return {
            "size": self.base.size,
            "side": int(frame.shape[0]),
            "cell": (int(frame.shape[0]) - 1) // self.base.size,
            "actions": list(ACTION_NAMES),
            "classes": self.classes,
            "arbitrators": list(self.arbitrators),
            "arbitrator": self.settings.arbitrator,
            "record": None if self.recorder is None else str(self.recorder.writer.path),
        }

    def unfinished(self) -> str | None:
        """A sentence about the episode in play, if it has begun and not ended (it is not
        recorded), else ``None``."""
        if self.done or self.step == 0:
            return None
        return (
            f"episode {self.episode + 1} of {self.settings.episodes} (seed {self.seed}) was "
            f"left after {self.step} step{'s' if self.step != 1 else ''}: not recorded"
        )

    def close(self) -> str | None:
        """End the session: flush and release the recording; returns :meth:`unfinished`."""
        with self.lock:
            if self.closed:
                return None
            note = self.unfinished()
            self.closed = True
            with self._ahead:
                self._ahead.notify_all()
            if self.recorder is not None:
                self.recorder.close()  # drops the unfinished episode, flushes
                self.recorder.writer.close()  # the session's own writer: releases the file
            return note

    def scoreboard(self) -> list[list[str]]:
        """Rows per finished episode: the map seed, then per player (the person first)
        outcome, steps and reward."""
        rows = []
        for r in self.results:
            for who, res in [(PERSON, r["person"]), *r["arbitrators"].items()]:
                prizes = f"{res['collected']}/{r['n_prizes']}"
                rows.append(
                    [str(r["seed"]), who, res["outcome"], str(res["steps"]),
                     f"{res['reward']:+g}", prizes]
                )  # fmt: skip
        return rows

