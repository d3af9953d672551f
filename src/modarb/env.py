"""Gymnasium adapters over the grid world's rules: ``modarb/PredatorPrize-v0`` and its
multi-objective twin ``modarb/PredatorPrize-MO-v0``.

The env holds one trial's arrays and calls :func:`modarb.domain.rules.step`; it contains no
rule of its own.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from modarb.domain.config import WorldConfig, check_probability
from modarb.domain.layout import parse_layout, render_text
from modarb.domain.render import render_rgb
from modarb.domain.rng import MAX_SEED, STREAM_WORLD, check_seed, new_rng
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
    PRIZES_LEFT,
    STEPS,
    step,
)

PLANE_AGENT, PLANE_PREDATOR, PLANE_PRIZE, PLANE_OBSTACLE = 0, 1, 2, 3
N_PLANES = 4
_SDL_ARROWS = (0x40000052, 0x40000051, 0x40000050, 0x4000004F)
"""SDL 2's key codes of the arrow keys Up, Down, Left, Right (pygame's ``K_UP`` ...)."""
KEYS_TO_ACTION: tuple[tuple[int, ...], ...] = tuple(
    (arrow, ord(letter)) for arrow, letter in zip(_SDL_ARROWS, "wsad", strict=True)
)
"""Per action (0 Up, 1 Down, 2 Left, 3 Right) the pygame key codes that press it: its arrow
key and one of W S A D (:meth:`PredatorPrizeEnv.get_keys_to_action`)."""


DEFAULT_P_OBSTACLE = 0.1
DEFAULT_P_CHASE = 0.5
"""The env's default difficulty (and ``modarb show``, ``play``, ``replay``'s): p_obstacle 0.1,
p_chase 0.5, where the default modules succeed in about two trials of three (docs/domain.md,
"Named variants"). The sweeps keep the thesis's grids and :class:`WorldConfig` its
p_obstacle 0.2, p_chase 1.0, at which they succeed in under 1 % of trials."""
DEFAULT_WORLD = WorldConfig(p_obstacle=DEFAULT_P_OBSTACLE, p_chase=DEFAULT_P_CHASE)
"""The env's world when none is given: the thesis's world at the env's default difficulty."""


class PredatorPrizeEnv(gym.Env[np.ndarray, np.int64]):
    """The predator-prize grid world of thesis Chapter 3, section 1.

    An agent collects prizes on an m x m grid while a predator chases it; obstacles cost a
    penalty every step the agent stands on one.

    Action Space
        ``Discrete(4)``: 0 Up, 1 Down, 2 Left, 3 Right. A move off the grid stays put.

    Observation Space
        ``MultiBinary((4, m, m))`` (``int8`` arrays): planes agent, predator, prizes,
        obstacles, 1 where the object is. (A binary space rather than a ``uint8`` box, so
        that libraries do not take the planes for a camera image.)

    Reward
        ``r_prize`` (+10) per prize collected, ``r_obstacle`` (-10) for every step that ends
        on an obstacle, ``r_predator`` (-100) on capture. ``info["reward_components"]`` splits
        each step's reward into ``[prize, obstacle, predator]``.

    Episode End
        Terminated on capture (failure) or when the last prize is collected (success);
        truncated after ``max_steps`` steps (failure). The registered spec carries the
        default limit (``max_episode_steps=1000``), so ``gym.make`` adds Gymnasium's
        ``TimeLimit(1000)``, which truncates at the same step as the env itself. An env made
        with another limit (``max_steps`` above 1000, or ``rules="original"``, which plays
        ``max_steps + 1`` steps) needs ``gym.make(..., max_episode_steps=N)`` with ``N`` its
        :attr:`step_limit`, or ``TimeLimit`` cuts its episodes short.

    Rules
        ``rules="standard"`` (the default) plays the thesis's text; ``rules="original"`` the
        rules its experiment ran: a capture is the same cell only (a swap passes), the
        capture step still pays the agent's cell (a success if it takes the last prize),
        maps draw every cell twice and keep maps without prizes, and one step more than
        ``max_steps`` is played. A :class:`~modarb.domain.rules.WorldRules` switches single
        rules (docs/domain.md). Under both, a capture pays ``r_predator``.

    Rendering
        ``render_mode="ansi"`` returns the map as text, ``"rgb_array"`` an RGB image, and
        ``"human"`` draws that image in a matplotlib window at every ``reset`` and ``step``
        (``render_fps`` frames a second). A window needs an interactive matplotlib backend
        (TkAgg, QtAgg, ...) and a display; under a non-interactive one (``MPLBACKEND=Agg``,
        a machine with no screen) the figure is kept up to date but nothing is shown.
        No pygame is needed.

    Starting State
        ``reset(seed=s)`` draws a random map from seed ``s`` exactly as the rollout engine
        does for trial seed ``s``: agent at the centre, predator at ``(0, 0)``, each other cell
        a prize with probability ``p_prize``, else an obstacle with probability
        ``p_obstacle``. ``reset(options={"layout": TEXT})`` places a fixed map instead;
        ``options`` may also set ``p_obstacle`` and ``p_chase`` for that episode. The
        defaults, p_obstacle 0.1 and p_chase 0.5 (:data:`DEFAULT_P_CHASE`), are a task the
        default modules often solve; the thesis's hardest corner is p_obstacle 0.5,
        p_chase 1.0, and :data:`VARIANTS` names sizes and difficulties.

    World
        ``world`` (a :class:`~modarb.domain.config.WorldConfig`) gives the whole world:
        size, p_prize, p_obstacle, p_chase, max_steps, the rewards and the rules. Keyword
        arguments named as its fields replace single ones, on ``world`` or, without it, on
        :data:`DEFAULT_WORLD` (the thesis's world at p_obstacle 0.1, p_chase 0.5):
        ``PredatorPrizeEnv(world=w, p_chase=0.3)``, ``PredatorPrizeEnv(size=5)``. A name
        that is no world field, or a bad value, is a ``ValueError`` naming it.
        :attr:`config` is the resulting world (``world`` itself when nothing is replaced).

    Example
        >>> import gymnasium as gym, modarb
        >>> env = gym.make("modarb/PredatorPrize-v0", size=5)
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape, obs.dtype.name
        ((4, 5, 5), 'int8')
        >>> from modarb.domain.config import WorldConfig
        >>> world = WorldConfig(size=5, p_chase=0.8, rules="original")
        >>> PredatorPrizeEnv(world=world).config == world
        True
        >>> PredatorPrizeEnv(world=world, p_chase=0.3).config.p_chase
        0.3
    """

    metadata = {"render_modes": ["ansi", "rgb_array", "human"], "render_fps": 4}  # noqa: RUF012

    def __init__(
        self,
        world: WorldConfig | None = None,
        *,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        if world is not None and not isinstance(world, WorldConfig):
            raise ValueError(
                f"world must be a WorldConfig (modarb.domain.config), got {type(world).__name__}"
            )
        base = DEFAULT_WORLD if world is None else world
        self.config = base.with_fields(**overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None, 'ansi', 'rgb_array' or 'human', got {render_mode!r}"
            )
        self.render_mode = render_mode
        m = self.config.size
        self.size = m
        self.action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = spaces.MultiBinary((N_PLANES, m, m))
        self._params = self.config.params()
        self._state = np.zeros(N_STATE, dtype=np.int64)
        self._prize = np.zeros((m, m), dtype=np.uint8)
        self._obstacle = np.zeros((m, m), dtype=np.uint8)
        self._components = np.zeros(3, dtype=np.float64)
        self._scratch = np.zeros(N_PREDATOR_ACTIONS, dtype=np.float64)
        self._rng: np.ndarray | None = None
        self._n_prizes = 0
        self._collected = 0
        self._obstacle_hits = 0
        self._captured = False
        self._success = False
        self._done = True
        self._window: Any = None  # (figure, image) of render mode 'human'

    @property
    def step_limit(self) -> int:
        """The most steps an episode can last: ``max_steps``, plus one under the rules'
        ``extra_step`` (the original rules)."""
        return int(self.config.params().limit)

    # -- Gymnasium API -------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            seed = check_seed(seed)  # a ValueError, before Gymnasium's own seed check
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"layout", "p_obstacle", "p_chase"}
        if unknown:
            raise ValueError(
                f"reset options may hold 'layout', 'p_obstacle', 'p_chase'; got {sorted(unknown)}"
            )
        p_obstacle = self.config.p_obstacle
        if "p_obstacle" in options:
            p_obstacle = self.config.check_p_obstacle(options["p_obstacle"])
        p_chase = self.config.p_chase
        if "p_chase" in options:
            p_chase = check_probability(options["p_chase"], "p_chase")
        self._params = self.config.params(p_chase)
        if seed is not None:
            self._rng = new_rng(check_seed(seed), STREAM_WORLD)
        elif self._rng is None:
            drawn = int(self.np_random.integers(0, MAX_SEED, dtype=np.int64))
            self._rng = new_rng(drawn, STREAM_WORLD)
        layout = options.get("layout")
        if layout is not None:
            start = parse_layout(layout, size=self.size)
            self._state, self._prize, self._obstacle = start.arrays()
        else:
            self.config.draw_map(self._rng, self._state, self._prize, self._obstacle, p_obstacle)
        self._n_prizes = int(self._state[PRIZES_LEFT])
        self._collected = 0
        self._obstacle_hits = 0
        self._captured = False
        self._success = False
        self._done = False
        self._components[:] = 0.0
        if self.render_mode == "human":
            self._show()
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        if not self.action_space.contains(action):
            raise ValueError(
                f"action must be an integer in 0..3 (Up, Down, Left, Right), got {action!r}"
            )
        assert self._rng is not None
        flags = step(
            self._state,
            self._prize,
            self._obstacle,
            int(action),
            self._params,
            self._rng,
            self._components,
            self._scratch,
        )
        if flags & F_COLLECTED:
            self._collected += 1
        if flags & F_ON_OBSTACLE:
            self._obstacle_hits += 1
        self._captured = bool(flags & F_CAPTURED)
        self._success = bool(flags & F_SUCCESS)
        self._done = bool(flags & F_DONE)
        terminated = self._captured or self._success
        truncated = bool(flags & F_TRUNCATED)
        reward = float(self._components.sum())
        if self.render_mode == "human":
            self._show()
        return self._observation(), reward, terminated, truncated, self._info()

    def render(self) -> Any:
        if self.render_mode == "ansi":
            return render_text(self._state, self._prize, self._obstacle) + "\n"
        if self.render_mode == "rgb_array":
            return render_rgb(self._state, self._prize, self._obstacle)
        if self.render_mode == "human":
            self._show()
        return None

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
        super().close()

    def _show(self) -> None:
        """Draw the current frame in the 'human' window (made on first use)."""
        import matplotlib.pyplot as plt

        frame = render_rgb(self._state, self._prize, self._obstacle)
        if self._window is None or not plt.fignum_exists(self._window[0].number):
            fig, ax = plt.subplots(figsize=(4, 4))
            ax.set_axis_off()
            fig.tight_layout(pad=0.2)
            self._window = (fig, ax.imshow(frame))
        fig, image = self._window
        image.set_data(frame)
        fig.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])

    def get_keys_to_action(self) -> dict[tuple[int, ...], int]:
        """Keys for :func:`gymnasium.utils.play.play`: the arrow keys and W A S D.

        Keys are pygame's (SDL 2) key codes, so that no pygame is needed to build the map:
        ``ord("w")`` and the arrow's code move Up (action 0), ``s`` and Down 1, ``a`` and
        Left 2, ``d`` and Right 3, as :data:`ACTION_NAMES` names them. ``play`` steps
        ``noop`` on frames with no key pressed; pass ``wait_on_player=True`` so that the
        agent moves only when a key is pressed (``noop=0`` would move it Up)::

            play(gym.make("modarb/PredatorPrize-v0", render_mode="rgb_array"),
                 wait_on_player=True, zoom=4)
        """
        return {
            (key,): action
            for action, keys in enumerate(KEYS_TO_ACTION)
            for key in keys
        }

    # -- views -----------------------------------------------------------------------------
    @property
    def trial_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Read-only views of the current ``(state, prize, obstacle)`` arrays."""
        views = []
        for a in (self._state, self._prize, self._obstacle):
            v = a.view()
            v.flags.writeable = False
            views.append(v)
        return views[0], views[1], views[2]

    def _observation(self) -> np.ndarray:
        m = self.size
        obs = np.zeros((N_PLANES, m, m), dtype=np.int8)
        obs[PLANE_AGENT, self._state[AR], self._state[AC]] = 1
        obs[PLANE_PREDATOR, self._state[PR], self._state[PC]] = 1
        obs[PLANE_PRIZE] = self._prize
        obs[PLANE_OBSTACLE] = self._obstacle
        return obs

    @classmethod
    def for_layout(
        cls, layout: str | None, size: int | None = None, **kwargs: Any
    ) -> PredatorPrizeEnv:
        """An env for a text ``layout`` (its size then replaces ``size``), or for random
        maps of side ``size`` (default: the world's) when ``layout`` is None; ``kwargs`` as
        the constructor's (``world=`` among them). The layout itself is given to
        ``reset(options={"layout": ...})``."""
        if layout is not None:
            size = parse_layout(layout).size
        if size is not None:
            kwargs["size"] = size
        return cls(**kwargs)

    def _info(self) -> dict[str, Any]:
        return {
            "reward_components": self._components.copy(),
            "collected": self._collected,
            "n_prizes": self._n_prizes,
            "obstacle_hits": self._obstacle_hits,
            "captured": self._captured,
            "success": self._success,
            "steps": int(self._state[STEPS]),
        }


class PredatorPrizeMOEnv(PredatorPrizeEnv):
    """Multi-objective twin of :class:`PredatorPrizeEnv` in MO-Gymnasium's convention.

    ``step`` returns the reward as a ``float32[3]`` vector ``[prize, obstacle, predator]``
    and the env exposes ``reward_space``; the scalar env's reward is this vector's sum.
    """

    def __init__(self, world: WorldConfig | None = None, **kwargs: Any) -> None:
        super().__init__(world, **kwargs)
        r = self.config.rewards
        low = np.minimum(r, 0.0).astype(np.float32)
        high = np.maximum(r, 0.0).astype(np.float32)
        self.reward_space = spaces.Box(low=low, high=high, shape=(3,), dtype=np.float32)
        self.reward_dim = 3

    def step(self, action: Any) -> tuple[np.ndarray, Any, bool, bool, dict[str, Any]]:
        obs, _, terminated, truncated, info = super().step(action)
        vec = np.asarray(info["reward_components"], dtype=np.float32)
        return obs, vec, terminated, truncated, info


ENV_ID = "modarb/PredatorPrize-v0"
MO_ENV_ID = "modarb/PredatorPrize-MO-v0"
STEP_LIMIT = 1000
"""``max_episode_steps`` of both registered ids: the default ``max_steps`` (thesis: 1000)."""


DIFFICULTIES = {"Easy": (0.1, 0.5), "Medium": (0.2, 0.8), "Hard": (0.4, 1.0)}
"""``(p_obstacle, p_chase)`` of each named difficulty. Their task difficulty
(p_obstacle + p_chase: 0.6, 1.0, 1.4) falls in the thesis's easy, medium and difficult band
(below 0.833, up to 1.167, above)."""
VARIANT_SIZES = (5, 9, 15)
"""Grid sides of the named variants (9: the thesis's)."""


def variant_id(size: int, difficulty: str) -> str:
    """The id of a named variant, as MiniGrid names its envs:
    ``modarb/PredatorPrize-9x9-Easy-v0``."""
    return f"modarb/PredatorPrize-{size}x{size}-{difficulty}-v0"


VARIANTS = {
    variant_id(m, name): {"size": m, "p_obstacle": po, "p_chase": pc}
    for m in VARIANT_SIZES
    for name, (po, pc) in DIFFICULTIES.items()
}
"""Every named variant's id and its env arguments (:func:`register_envs` registers them)."""


def register_envs() -> None:
    """Register both env ids and the named variants with Gymnasium (idempotent)."""
    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID, entry_point="modarb.env:PredatorPrizeEnv", max_episode_steps=STEP_LIMIT
        )
    for vid, kwargs in VARIANTS.items():
        if vid not in gym.registry:
            gym.register(
                id=vid,
                entry_point="modarb.env:PredatorPrizeEnv",
                max_episode_steps=STEP_LIMIT,
                kwargs=kwargs,
            )
    if MO_ENV_ID not in gym.registry:
        # Gymnasium's passive checker requires a scalar reward; MO-Gymnasium's make()
        # disables it for the same reason.
        gym.register(
            id=MO_ENV_ID,
            entry_point="modarb.env:PredatorPrizeMOEnv",
            max_episode_steps=STEP_LIMIT,
            disable_env_checker=True,
        )


__all__ = [
    "DEFAULT_P_CHASE",
    "DEFAULT_P_OBSTACLE",
    "DEFAULT_WORLD",
    "DIFFICULTIES",
    "VARIANTS",
    "PredatorPrizeEnv",
    "PredatorPrizeMOEnv",
    "register_envs",
    "variant_id",
]
