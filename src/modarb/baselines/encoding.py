"""What a flat deep RL agent sees of ``modarb/PredatorPrize-v0``, and which tasks it trains on.

Both are Gymnasium wrappers over the real env (no rule of their own, STYLE principle 1):

* :class:`EgocentricObservation` re-centres the env's four m x m planes on the agent: a
  ``(2m-1) x (2m-1)`` window whose centre cell is always the agent, so the same relative
  position of a prize, an obstacle or the predator is the same input wherever the agent
  stands. That is the view the modules have (their state is the object's offset from the
  agent, thesis Chapter 3, 2.1), given here to the network for all objects at once. The
  agent plane would be constant, so it is replaced by a plane marking the cells inside the
  grid (a move into a 0 cell stays put). The window is flattened to a vector for an MLP.
* :class:`TaskDistribution` makes every training episode a fresh random map, with
  ``p_obstacle`` and ``p_chase`` drawn uniformly from two grids (by default the thesis's
  11 x 11), from its own seeded generator (STYLE principle 3).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from modarb.domain.rng import MAX_SEED
from modarb.env import N_PLANES, PLANE_AGENT, PredatorPrizeEnv

EGO_PLANES = ("predator", "prize", "obstacle", "inside")
"""Planes of the egocentric window, in order: planes 1-3 of the env's observation, shifted so
the agent sits at the centre, then 1 for cells inside the grid."""


def egocentric_size(size: int) -> int:
    """Length of the flat egocentric observation of an m x m world: ``4 * (2m-1)**2``."""
    return len(EGO_PLANES) * (2 * size - 1) ** 2


def egocentric(obs: np.ndarray) -> np.ndarray:
    """The egocentric ``uint8[4 * (2m-1)**2]`` vector of one env observation
    ``int8[4, m, m]`` (see :class:`EgocentricObservation`).

    >>> from modarb.env import PredatorPrizeEnv
    >>> env = PredatorPrizeEnv(size=5)
    >>> obs, _ = env.reset(seed=0)
    >>> x = egocentric(obs).reshape(4, 9, 9)
    >>> int(x[3].sum()), int(x[3, 4, 4])    # 25 cells inside the grid; the agent's is one
    (25, 1)
    """
    planes = np.asarray(obs)
    if planes.ndim != 3 or planes.shape[0] != N_PLANES or planes.shape[1] != planes.shape[2]:
        raise ValueError(f"obs must be the env's [4, m, m] planes, got shape {planes.shape}")
    m = planes.shape[1]
    w = 2 * m - 1
    where = np.flatnonzero(planes[PLANE_AGENT])
    if where.size != 1:
        raise ValueError("obs must mark exactly one agent cell in plane 0")
    r, c = divmod(int(where[0]), m)
    out = np.zeros((len(EGO_PLANES), w, w), dtype=np.uint8)
    r0, c0 = m - 1 - r, m - 1 - c
    out[:3, r0 : r0 + m, c0 : c0 + m] = planes[1:]
    out[3, r0 : r0 + m, c0 : c0 + m] = 1
    return out.reshape(-1)


class EgocentricObservation(gym.ObservationWrapper):
    """The env's observation as the egocentric flat vector of :func:`egocentric`.

    Observation Space
        ``Box(0, 1, (4 * (2m-1)**2,), uint8)``: predator, prizes, obstacles and
        inside-the-grid planes of a ``(2m-1) x (2m-1)`` window centred on the agent, flat
        (SB3 casts it to float; uint8 keeps DQN's replay buffer 4 times smaller).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        inner = env.unwrapped
        if not isinstance(inner, PredatorPrizeEnv):
            raise ValueError(
                f"EgocentricObservation wraps a PredatorPrizeEnv, got {type(inner).__name__}"
            )
        self.observation_space = spaces.Box(
            0, 1, shape=(egocentric_size(inner.size),), dtype=np.uint8
        )

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return egocentric(observation)


class TaskDistribution(gym.Wrapper):
    """Every ``reset()`` without options plays a random map of a random setting.

    ``p_obstacle`` and ``p_chase`` are drawn uniformly from the given grids and, unless
    ``reset`` is given one, the map's seed uniformly from ``[0, 2**63)``, all from a
    generator seeded by ``seed``. A ``reset(options=...)`` passes through unchanged (so
    evaluation can replay a sweep's trial).
    """

    def __init__(
        self,
        env: gym.Env,
        p_obstacle: tuple[float, ...],
        p_chase: tuple[float, ...],
        seed: int,
    ) -> None:
        super().__init__(env)
        if not p_obstacle or not p_chase:
            raise ValueError("TaskDistribution needs at least one p_obstacle and one p_chase")
        self.p_obstacle = tuple(float(v) for v in p_obstacle)
        self.p_chase = tuple(float(v) for v in p_chase)
        self._draw = np.random.default_rng(seed)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        if options is None:
            po = self.p_obstacle[int(self._draw.integers(len(self.p_obstacle)))]
            pc = self.p_chase[int(self._draw.integers(len(self.p_chase)))]
            options = {"p_obstacle": po, "p_chase": pc}
            if seed is None:
                seed = int(self._draw.integers(0, MAX_SEED, dtype=np.int64))
        return self.env.reset(seed=seed, options=options)


def make_env(
    size: int = 9,
    p_prize: float = 0.2,
    max_steps: int = 1000,
    p_obstacle: tuple[float, ...] | None = None,
    p_chase: tuple[float, ...] | None = None,
    seed: int = 0,
) -> gym.Env:
    """``modarb/PredatorPrize-v0`` (through ``gymnasium.make``) with the egocentric
    observation, and with the task distribution when both grids are given."""
    from modarb.env import ENV_ID, register_envs

    register_envs()
    env = gym.make(
        ENV_ID,
        size=size,
        p_prize=p_prize,
        p_obstacle=max(p_obstacle) if p_obstacle else 0.2,
        max_steps=max_steps,
        disable_env_checker=True,
    )
    env = EgocentricObservation(env)
    if p_obstacle is not None and p_chase is not None:
        env = TaskDistribution(env, p_obstacle, p_chase, seed)
    return env


__all__ = [
    "EGO_PLANES",
    "EgocentricObservation",
    "TaskDistribution",
    "egocentric",
    "egocentric_size",
    "make_env",
]
