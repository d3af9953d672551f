"""A Gymnasium wrapper that records any policy driving ``modarb/PredatorPrize-v0``."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from modarb.demos.format import DemoEpisode, DemoWriter, EpisodeSettings
from modarb.domain.config import check_probability
from modarb.domain.layout import parse_layout
from modarb.domain.rng import MAX_SEED, check_seed
from modarb.domain.rules import AC, AR, PC, PR
from modarb.env import PredatorPrizeEnv


class RecordDemos(gym.Wrapper):
    """Records every finished episode of the wrapped env to a demonstrations file.

    ``env`` must be (or wrap) :class:`~modarb.env.PredatorPrizeEnv`. ``demos`` is a
    :class:`~modarb.demos.format.DemoWriter` or a file path (a writer is then opened, and
    closed with the wrapper; an existing file is appended to). ``source`` and ``policy`` name
    what drives the env (:class:`~modarb.demos.format.EpisodeSettings`).

    Each ``reset`` starts an episode: with ``seed=None`` the wrapper draws a seed and passes it
    on, so that every episode replays exactly from its recorded seed. An episode is written
    when it ends (terminated or truncated); one abandoned by an early ``reset`` or ``close`` is
    dropped (:attr:`dropped` counts them). Before each ``step``, :meth:`note` may say who chose
    the action and whether advice was shown (as ``modarb play --human`` does).

    Example
        >>> import gymnasium as gym, modarb, tempfile, os
        >>> from modarb.demos import RecordDemos, load_demos
        >>> path = os.path.join(tempfile.mkdtemp(), "mine.parquet")
        >>> env = RecordDemos(gym.make("modarb/PredatorPrize-v0", size=5), path, policy="always-up")
        >>> for seed in range(2):
        ...     obs, info = env.reset(seed=seed)
        ...     done = False
        ...     while not done:
        ...         obs, r, terminated, truncated, info = env.step(0)
        ...         done = terminated or truncated
        >>> env.close()
        >>> load_demos(path).n_episodes
        2
    """

    def __init__(
        self,
        env: gym.Env,
        demos: DemoWriter | str | Any,
        source: str = "policy",
        policy: str = "script",
        agent_seed: Callable[[int], int | None] | None = None,
        tau: float | None = None,
        class_weights: Mapping[str, float] | None = None,
        modules: str | None = None,
        session: str | None = None,
    ) -> None:
        super().__init__(env)
        base = env.unwrapped
        if not isinstance(base, PredatorPrizeEnv):
            raise ValueError(
                f"RecordDemos records modarb's PredatorPrizeEnv; got {type(base).__name__}"
            )
        self._base: PredatorPrizeEnv = base
        self._owns = not isinstance(demos, DemoWriter)
        self.writer = DemoWriter(demos) if self._owns else demos
        # A check of the names once, here, rather than at the first finished episode.
        EpisodeSettings(source, policy, 0, base.config, tau=tau, class_weights=class_weights)
        self._fixed = dict(source=source, policy=policy, tau=tau, class_weights=class_weights,
                           modules=modules, session=session)  # fmt: skip
        self._agent_seed = agent_seed
        self._seeds = np.random.default_rng()
        self._settings: EpisodeSettings | None = None
        self._rows: list[tuple] = []
        self._note: tuple[str | None, bool] = (None, False)
        self.dropped = 0
        self.recorded: list[int] = []
        """File indices of the episodes this wrapper wrote."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if self._rows:
            self.dropped += 1
        self._rows = []
        seed = int(self._seeds.integers(0, MAX_SEED)) if seed is None else check_seed(seed)
        obs, info = self.env.reset(seed=seed, options=options)
        options = options or {}
        world = self._base.config
        changes = {}
        for name in ("p_obstacle", "p_chase"):
            if name in options:
                changes[name] = check_probability(options[name], name)
        if changes:
            from dataclasses import replace

            world = replace(world, **changes)
        layout = options.get("layout")
        if layout is not None:
            layout = parse_layout(layout, size=world.size).to_text()
        agent_seed = None if self._agent_seed is None else self._agent_seed(seed)
        self._settings = EpisodeSettings(
            seed=seed, world=world, layout=layout, agent_seed=agent_seed, **self._fixed
        )
        return obs, info

    def note(self, actor: str | None = None, advice_shown: bool = False) -> None:
        """Who chooses the next action (default: the policy) and whether advice is shown."""
        self._note = (actor, bool(advice_shown))

    def step(self, action):
        if self._settings is None:
            raise RuntimeError("reset() must be called before step()")
        state, prize, obstacle = self._base.trial_arrays
        before = (
            int(state[AR]), int(state[AC]), int(state[PR]), int(state[PC]),
            np.flatnonzero(prize.ravel()).astype(np.int16),
            np.flatnonzero(obstacle.ravel()).astype(np.int16),
        )  # fmt: skip
        obs, reward, terminated, truncated, info = self.env.step(action)
        actor, shown = self._note
        self._note = (None, False)
        self._rows.append(
            (*before, int(action), float(np.sum(info["reward_components"])), bool(terminated),
             bool(truncated), bool(info["captured"]), bool(info["success"]),
             actor or self._settings.policy, shown)
        )  # fmt: skip
        if terminated or truncated:
            self.recorded.append(self.writer.add(self._episode()))
            self._rows = []
        return obs, reward, terminated, truncated, info

    def _episode(self) -> DemoEpisode:
        rows = self._rows
        col = list(zip(*rows, strict=True))
        return DemoEpisode(
            settings=self._settings,
            agent=np.array([col[0], col[1]], dtype=np.int16).T,
            predator=np.array([col[2], col[3]], dtype=np.int16).T,
            prize_counts=np.array([len(p) for p in col[4]], dtype=np.int64),
            prize_cells=np.concatenate(col[4]).astype(np.int16),
            obstacle_cells=col[5][0],
            action=np.array(col[6], dtype=np.int8),
            reward=np.array(col[7], dtype=np.float64),
            terminated=np.array(col[8], dtype=bool),
            truncated=np.array(col[9], dtype=bool),
            captured=np.array(col[10], dtype=bool),
            success=np.array(col[11], dtype=bool),
            actor=tuple(col[12]),
            advice_shown=np.array(col[13], dtype=bool),
        )

    def close(self) -> None:
        if self._rows:
            self.dropped += 1
            self._rows = []
        if self._owns:
            self.writer.close()
        else:
            self.writer.flush()
        super().close()


def record_policy(
    env: RecordDemos,
    policy: Callable[[np.ndarray], int],
    seeds: Iterable[int],
    before_episode: Callable[[int], None] | None = None,
    progress: Callable[[int], None] | None = None,
) -> int:
    """Play one episode per seed with ``policy(obs) -> action`` in a :class:`RecordDemos`
    env (``before_episode(seed)`` first, e.g. an agent's ``reset``); returns the episodes
    played. Every finished episode is in the file when this returns or is interrupted."""
    done_episodes = 0
    for seed in seeds:
        if before_episode is not None:
            before_episode(int(seed))
        obs, _ = env.reset(seed=int(seed))
        while True:
            obs, _, terminated, truncated, _ = env.step(int(policy(obs)))
            if terminated or truncated:
                break
        done_episodes += 1
        if progress is not None:
            progress(done_episodes)
    return done_episodes
