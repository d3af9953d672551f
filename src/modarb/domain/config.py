"""Settings of the grid world, checked once, before any compiled code runs."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from modarb.domain.rules import MAX_REDRAWS, Params, WorldRules, random_map, world_rules

STANDARD_RULES = WorldRules()

THESIS_P_OBSTACLE = tuple(round(0.05 * i, 2) for i in range(11))
"""The thesis's grid of obstacle probabilities, 0, 0.05, ..., 0.5 (Chapter 4, section 5)."""
THESIS_P_CHASE = tuple(round(0.5 + 0.05 * i, 2) for i in range(11))
"""The thesis's grid of chase probabilities as its text gives them, 0.5, 0.55, ..., 1.0."""
ORIGINAL_P_CHASE = tuple(round(0.05 * i, 2) for i in range(11))
"""The chase probabilities the original experiment ran, 0, 0.05, ..., 0.5 (main.py's loop),
which the thesis's figures label 0.5 ... 1.0 (:data:`THESIS_AXIS_OFFSET` added)."""
THESIS_AXIS_OFFSET = 0.5
"""What the thesis's p_chase axis adds to the original experiment's chase probability."""
MAX_SIZE = 100
"""Largest side of a world: 100 x 100 = 10,000 cells (the thesis: 9 x 9). Memory grows with
the cells (an env's arrays, a map's draw) and faster in the engine's per-trial scratch, so a
size beyond it is refused before anything is allocated."""
MAX_STEPS = 1_000_000
"""Largest step limit of a trial: 1000 times the thesis's 1000, far inside the engine's
``int64`` step counter; a recorded trace of one trial then stays below 40 MB."""
MAX_EXPECTED_DRAWS = 1e6
"""Most random-map draws a world may need on average: a map without a prize is drawn again,
so a ``p_prize`` so small that prize-less maps are the rule is refused rather than left to
redraw (nearly) forever in compiled code."""


def check_probability(value: object, field: str) -> float:
    """Return ``value`` as a float in [0, 1], or raise ``ValueError`` naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{field} must be a number in [0, 1], got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0.0 or v > 1.0:
        raise ValueError(f"{field} must be a number in [0, 1], got {v!r}")
    return v


def check_int(value: object, field: str, minimum: int, maximum: int | None = None) -> int:
    """Return ``value`` as an int in ``[minimum, maximum]`` (no upper bound when ``maximum``
    is None), or raise ``ValueError`` naming ``field``."""
    allowed = f">= {minimum}" if maximum is None else f">= {minimum} and <= {maximum:,}"
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{field} must be an integer {allowed}, got {value!r}")
    v = int(value)
    if v < minimum or (maximum is not None and v > maximum):
        raise ValueError(f"{field} must be an integer {allowed}, got {v}")
    return v


def check_finite(value: object, field: str) -> float:
    """Return ``value`` as a finite float, or raise ``ValueError`` naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{field} must be a finite number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{field} must be a finite number, got {v!r}")
    return v


def _round_up(x: float) -> float:
    """``x > 0`` rounded up to 3 significant digits (a bound that, printed, still holds)."""
    unit = 10.0 ** (math.floor(math.log10(x)) - 2)
    return math.ceil(x / unit) * unit


@dataclass(frozen=True)
class WorldConfig:
    """The predator-prize world's parameters (thesis Chapter 3, sections 1 and 3).

    Structural settings (``size``) fix array shapes; the rest are per-trial values.
    Constructing one validates every field and raises ``ValueError`` naming the field.
    """

    size: int = 9
    """Side m of the m x m grid, 3 .. :data:`MAX_SIZE` (100). Thesis: 9."""
    p_prize: float = 0.2
    """Probability that a free cell of a random map holds a prize. Thesis: 0.2."""
    p_obstacle: float = 0.2
    """Probability that a free cell of a random map holds an obstacle. Thesis: 0 .. 0.5."""
    p_chase: float = 1.0
    """Probability that the predator chases rather than moves at random. Thesis: 0.5 .. 1."""
    max_steps: int = 1000
    """Steps after which a trial ends as a failure (truncated), 1 .. :data:`MAX_STEPS`
    (1,000,000). Thesis: 1000."""
    r_prize: float = 10.0
    """Reward for collecting a prize. Thesis: +10."""
    r_obstacle: float = -10.0
    """Reward for every step that ends on an obstacle. Thesis: -10."""
    r_predator: float = -100.0
    """Reward for being captured. Thesis: -100."""
    rules: WorldRules = STANDARD_RULES
    """The rule set: 'standard' (the thesis's text, the default), 'original' (the rules its
    experiment ran) or a WorldRules with single rules switched (docs/domain.md)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "size", check_int(self.size, "size", 3, MAX_SIZE))
        for name in ("p_prize", "p_obstacle", "p_chase"):
            object.__setattr__(self, name, check_probability(getattr(self, name), name))
        object.__setattr__(self, "rules", world_rules(self.rules))
        self.check_p_obstacle(self.p_obstacle)
        object.__setattr__(self, "max_steps", check_int(self.max_steps, "max_steps", 1, MAX_STEPS))
        for name in ("r_prize", "r_obstacle", "r_predator"):
            object.__setattr__(self, name, check_finite(getattr(self, name), name))

    def with_fields(self, **overrides: Any) -> WorldConfig:
        """This world with the fields ``overrides`` replaced (checked as the constructor
        checks them); a ``ValueError`` names a field a world does not have. ``self`` itself
        when nothing is replaced."""
        if not overrides:
            return self
        unknown = sorted(set(overrides) - set(WORLD_CONFIG_FIELDS))
        if unknown:
            raise ValueError(
                f"unknown world field(s) {', '.join(unknown)}; a world has "
                f"{', '.join(WORLD_CONFIG_FIELDS)}"
            )
        return replace(self, **overrides)

    def to_dict(self) -> dict[str, Any]:
        """Every field as a plain JSON value (rules by their set's name, or a table of their
        fields when they are no named set); :meth:`from_dict` reads it back."""
        d: dict[str, Any] = {name: getattr(self, name) for name in WORLD_CONFIG_FIELDS}
        d["rules"] = self.rules.name if self.rules.name != "custom" else self.rules.to_dict()
        return d

    @classmethod
    def from_dict(cls, data: object, field: str = "world") -> WorldConfig:
        """The world of a :meth:`to_dict` mapping (fields left out keep their defaults), or
        ``data`` itself if it is a world; a ``ValueError`` naming ``field`` for anything
        else, or naming the bad field."""
        if isinstance(data, WorldConfig):
            return data
        if not isinstance(data, dict):
            raise ValueError(
                f"{field} must be a WorldConfig or a table of its fields, got {data!r}"
            )
        try:
            return cls().with_fields(**data)
        except ValueError as exc:
            raise ValueError(f"{field}: {exc}") from None

    @property
    def exclusive(self) -> bool:
        """Whether a cell's prize and obstacle share one draw (the standard map draw), so
        that ``p_prize + p_obstacle`` must be at most 1."""
        return self.rules.map_draw == "exclusive"

    def check_p_obstacle(self, value: object, field: str = "p_obstacle") -> float:
        """``value`` as an obstacle probability this world's map draw can take: a number in
        [0, 1] and, under the exclusive draw (a cell's prize and obstacle share one draw),
        at most ``1 - p_prize``; else a ``ValueError`` naming ``field``. The one check of
        obstacle probabilities (config, env, engine and in-task learners call it)."""
        v = check_probability(value, field)
        if self.exclusive and self.p_prize + v > 1.0 + 1e-12:
            raise ValueError(
                f"p_prize + {field} must be at most 1 under the exclusive map draw, got "
                f"{self.p_prize} + {v}"
            )
        return v

    @property
    def rewards(self) -> np.ndarray:
        """``float64[3]``: ``[r_prize, r_obstacle, r_predator]`` as the rules take them."""
        return np.array([self.r_prize, self.r_obstacle, self.r_predator], dtype=np.float64)

    def params(self, p_chase: float | None = None, limit: int | None = None) -> Params:
        """The compiled rules' :class:`~modarb.domain.rules.Params` for one trial at
        ``p_chase`` (default: this config's); ``limit`` replaces the step limit (default:
        ``max_steps``, plus one under ``rules.extra_step``)."""
        if limit is None:
            limit = self.max_steps + (1 if self.rules.extra_step else 0)
        return Params(
            float(self.p_chase if p_chase is None else p_chase),
            int(limit),
            self.r_prize,
            self.r_obstacle,
            self.r_predator,
            self.rules.capture_code,
            self.rules.score_capture_step,
        )

    def draw_map(
        self,
        rng: np.ndarray,
        state: np.ndarray,
        prize: np.ndarray,
        obstacle: np.ndarray,
        p_obstacle: float | None = None,
    ) -> None:
        """Draw this world's random map into ``state``, ``prize`` and ``obstacle`` (of side
        ``size``) from ``rng`` (the world stream): :func:`~modarb.domain.rules.random_map`
        at the world's size, ``p_prize`` and map draw, at ``p_obstacle`` (default: the
        world's; a given one is not checked here). Checks
        :meth:`require_random_maps` first; a ``ValueError`` if no map could be drawn."""
        self.require_random_maps()
        po = self.p_obstacle if p_obstacle is None else float(p_obstacle)
        m = self.size
        if not random_map(m, self.p_prize, po, self.rules.map_code, rng, state, prize, obstacle):
            raise ValueError(
                f"no map with a prize in {MAX_REDRAWS} draws: p_prize {self.p_prize} is too "
                f"small for size {m}"
            )

    def require_random_maps(self) -> None:
        """Raise unless random maps can be drawn in reasonable time.

        Under the exclusive draw (the standard rules) a map without a prize is drawn again,
        so ``p_prize`` must be > 0 and the expected number of draws, ``1 / (1 - (1 -
        p_prize) ** (size * size - 2))`` (each cell but the agent's and the predator's may
        hold a prize), at most :data:`MAX_EXPECTED_DRAWS`. The independent draw (the
        original rules) keeps every map. Every entry point that draws random maps calls this
        before compiled code runs.
        """
        if not self.exclusive:
            return
        if self.p_prize <= 0.0:
            raise ValueError(
                "p_prize must be > 0 to draw random maps (a map with no prize is redrawn); "
                "pass a layout instead"
            )
        free = self.size * self.size - 2
        log_none = free * math.log1p(-self.p_prize) if self.p_prize < 1.0 else -math.inf
        p_some = -math.expm1(log_none)  # probability that a draw holds a prize
        if p_some * MAX_EXPECTED_DRAWS < 1.0:
            lowest = _round_up(-math.expm1(math.log1p(-1.0 / MAX_EXPECTED_DRAWS) / free))
            draws = 1.0 / p_some
            about = f"about {draws:.3g}" if math.isfinite(draws) else "more than 1e+308"
            raise ValueError(
                f"p_prize {self.p_prize:g} is too small for size {self.size}: a random map "
                f"holds a prize with probability {p_some:.3g} only, so drawing one would take "
                f"{about} draws on average (at most {MAX_EXPECTED_DRAWS:.0e} allowed); use "
                f"p_prize >= {lowest:.3g} at this size, or pass a layout"
            )


WORLD_CONFIG_FIELDS = tuple(f.name for f in fields(WorldConfig))
"""The fields of a :class:`WorldConfig`, in order."""
