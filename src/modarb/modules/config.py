"""The options of module training: :class:`TrainConfig` and the original procedure's
schedules (the numbers of the original code's ``config.py``).

Kept apart from :mod:`modarb.modules.training` so that the modules file
(:mod:`modarb.modules.artifact`), which records a ``TrainConfig``, does not import the trainer.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from modarb.domain.config import MAX_SIZE, STANDARD_RULES, WorldConfig, check_int
from modarb.domain.rng import check_seed
from modarb.domain.rules import Params, WorldRules, world_rules
from modarb.modules.classes import PLANES

MAX_TRAIN_PLACEMENTS = 10_000_000
"""Most (agent cell, object cell) placements of one class's training: ``size**4`` in the
standard procedure, so ``size`` is at most 56 there. Each placement takes 40 bytes of work
arrays (400 MB at the limit), so a larger training is refused before anything is allocated."""
MAX_TRAIN_EPISODES = 10_000_000_000
"""Most episodes of one class's training (episodes per placement times placements; the
thesis's 9 x 9 default is 65,610): a larger budget, weeks of work, is refused at once."""
MAX_EPISODE_STEPS = 1_000_000
"""Most steps of one training episode (the world's own step limit)."""
SCHEDULES = ("global", "per-placement")
PROCEDURES = ("standard", "original")


@dataclass(frozen=True)
class OriginalSchedule:
    """How the original code trains the classes of one plane (``reinforceM1.py`` prize,
    ``reinforceM2.py`` obstacle, ``reinforceM3.py`` predator; numbers from ``config.py``).

    In episode ``e = 0 .. N-1`` of a placement the greedy action is taken with probability
    ``min(exploit_start + e / N, exploit_cap)`` and the learning rate is ``1 - e / N``.
    """

    episodes: int
    """N, episodes per placement (NUM_EPISODE_M1..M3)."""
    lam: float
    """Trace decay lambda (LAMBDA_M1..M3)."""
    exploit_start: float
    """Probability of the greedy action in a placement's first episode."""
    exploit_cap: float
    """Largest probability of the greedy action."""


ORIGINAL_SCHEDULES = {
    "prize": OriginalSchedule(episodes=100, lam=0.8, exploit_start=0.5, exploit_cap=0.95),
    "obstacle": OriginalSchedule(episodes=10, lam=0.8, exploit_start=0.0, exploit_cap=0.95),
    "predator": OriginalSchedule(episodes=20, lam=0.9, exploit_start=0.0, exploit_cap=0.99),
}
"""The original procedure's schedule of each plane's classes."""
ORIGINAL_EPISODES = tuple(ORIGINAL_SCHEDULES[p].episodes for p in PLANES)
"""The original's episodes per placement, prize / obstacle / predator: (100, 10, 20)."""
ORIGINAL_MAX_STEPS = 100
"""Step cap of an original training episode (MAX_STEP_EACH_EPISODE_M1..M3)."""
ORIGINAL_SIZE = 10
"""Table size of an original module set: VRANGE 9 gives 19 x 19 tables, those of a 10-world."""


@dataclass(frozen=True)
class TrainConfig:
    """Options of module training. The thesis fixes none of these but the size."""

    size: int = 9
    """Side m of the training world (thesis: 9, the size of the test world)."""
    episodes: int = 10
    """Episodes per (agent cell, object cell) placement (thesis: MAX_NUM_EPISODE, unstated)."""
    lam: float = 0.8
    """Trace decay lambda of SARSA(lambda) (unstated in the thesis)."""
    max_episode_steps: int = 40
    """Step cap of one training episode (thesis: MAX_NUM_STEP, unstated)."""
    schedule: str = "global"
    """Annealing counter of eqs. 9-10: 'global' counts every episode of the whole training,
    which runs in rounds of one episode per placement, in a fresh random order each round;
    'per-placement' follows Algorithm 1's loops literally and restarts at every placement."""
    seed: int = 0
    """Root seed; class k trains on stream STREAM_TRAIN of seed + k."""
    procedure: str = "standard"
    """'standard': the trainer above, with the options above. 'original': the thesis's
    experiment as its code trained (docs/modules.md): every class (each needs a ``vision``)
    on a (vision+1)-sided world with the agent at its 4 corners, the per-plane episodes,
    lambda and schedules of ``ORIGINAL_SCHEDULES``, 100-step episodes, traces never cleared,
    the coin-flip tie rule; ``episodes``, ``lam``, ``max_episode_steps`` and ``schedule``
    then stay at their defaults."""
    original_episodes: tuple[int, ...] = ORIGINAL_EPISODES
    """For procedure 'original': episodes per placement of the prize, obstacle and predator
    planes' classes (the original's 100 / 10 / 20; smaller for a quick run)."""
    rules: WorldRules = STANDARD_RULES
    """The world's rule set the training plays ('standard', 'original' or a WorldRules;
    :meth:`for_world` takes a world's): its ``capture`` rule decides contact for a class
    whose contact is 'capture' (the thesis's predator): 'swap', the same cell or a swap,
    'cell', the same cell only. The training world holds the agent and one object, caps its
    episodes by ``max_episode_steps`` and draws no map, so the other rules do not arise
    there. A file records the rules unless they are the standard ones."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "rules", world_rules(self.rules))
        check_int(self.size, "size", 2, MAX_SIZE)
        check_int(self.episodes, "episodes", 1, MAX_TRAIN_EPISODES)
        check_int(self.max_episode_steps, "max_episode_steps", 1, MAX_EPISODE_STEPS)
        if not isinstance(self.lam, int | float) or not 0.0 <= float(self.lam) <= 1.0:
            raise ValueError(f"lam (lambda) must be a number in [0, 1], got {self.lam!r}")
        object.__setattr__(self, "lam", float(self.lam))
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {self.schedule!r}")
        check_seed(self.seed)
        if self.procedure not in PROCEDURES:
            raise ValueError(f"procedure must be one of {PROCEDURES}, got {self.procedure!r}")
        eps = self.original_episodes
        if (
            not isinstance(eps, tuple | list)
            or len(eps) != len(PLANES)
            or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in eps)
        ):
            raise ValueError(
                "original_episodes must be 3 integers >= 1 (prize, obstacle, predator), "
                f"got {eps!r}"
            )
        object.__setattr__(self, "original_episodes", tuple(int(n) for n in eps))
        if self.procedure == "standard":
            places = self.size**4
            if places > MAX_TRAIN_PLACEMENTS:
                raise ValueError(
                    f"size must be at most 56 to train: a {self.size} x {self.size} world has "
                    f"{places:,} placements, more than {MAX_TRAIN_PLACEMENTS:,} (their work "
                    f"arrays would take {places * 40 / 1e9:.1f} GB), got {self.size}"
                )
            if self.episodes * places > MAX_TRAIN_EPISODES:
                raise ValueError(
                    f"episodes must be at most {MAX_TRAIN_EPISODES // places:,} at size "
                    f"{self.size}: {self.episodes:,} per placement x {places:,} placements = "
                    f"{self.episodes * places:,} episodes a class, more than "
                    f"{MAX_TRAIN_EPISODES:,}"
                )
        elif max(eps) > MAX_TRAIN_EPISODES // (4 * MAX_SIZE**2):
            # A class trains on at most 4 x 100**2 placements (corners x object cells).
            raise ValueError(
                f"original_episodes must be at most {MAX_TRAIN_EPISODES // (4 * MAX_SIZE**2):,} "
                f"each (x up to {4 * MAX_SIZE**2:,} placements, at most "
                f"{MAX_TRAIN_EPISODES:,} episodes a class), got {eps!r}"
            )
        if self.procedure == "original":
            for field, fixed in (
                ("episodes", "per class by original_episodes"),
                ("lam", "per class: " + " / ".join(str(ORIGINAL_SCHEDULES[p].lam) for p in PLANES)),
                ("max_episode_steps", f"at {ORIGINAL_MAX_STEPS}"),
                ("schedule", "per class"),
            ):
                if getattr(self, field) != getattr(_STANDARD, field):
                    raise ValueError(
                        f"{field} does not apply to procedure 'original', which fixes it "
                        f"{fixed}; leave it at {getattr(_STANDARD, field)!r}"
                    )

    @classmethod
    def for_world(cls, world: WorldConfig, **options: Any) -> TrainConfig:
        """Training for ``world``: its size and rule set; ``options`` are further fields."""
        if not isinstance(world, WorldConfig):
            raise ValueError(f"world must be a WorldConfig, got {type(world).__name__}")
        return cls(**({"size": world.size, "rules": world.rules} | options))

    @classmethod
    def original(cls, seed: int = 0, **options: Any) -> TrainConfig:
        """The original procedure at its own table size (:data:`ORIGINAL_SIZE`);
        ``options`` are further fields (``original_episodes``, ``size``)."""
        return cls(procedure="original", seed=seed, **({"size": ORIGINAL_SIZE} | options))

    def params(self, p_chase: float) -> Params:
        """The rules' :class:`~modarb.domain.rules.Params` of the training world, a chasing
        object moving at ``p_chase`` (its class's): the rule codes of :attr:`rules`, as
        :meth:`WorldConfig.params <modarb.domain.config.WorldConfig.params>` builds them for
        every world. The trainer reads its ``p_chase`` and rule codes (its step limit and
        rewards are the world's defaults, unused there: a class has its own reward and the
        training its own step cap)."""
        return WorldConfig(rules=self.rules).params(p_chase)

    def to_dict(self) -> dict[str, Any]:
        """The fields that apply to the procedure, JSON-able (a standard config omits the
        original's fields, and standard rules are left out, so that files written before
        those fields existed keep their checksum; other rules by their set's name, or a
        table of their fields)."""
        d = asdict(self)
        if self.rules == STANDARD_RULES:
            del d["rules"]  # as files written before the field existed
        else:
            d["rules"] = self.rules.name if self.rules.name != "custom" else self.rules.to_dict()
        if self.procedure == "standard":
            del d["procedure"], d["original_episodes"]
        else:
            for field in ("episodes", "lam", "max_episode_steps", "schedule"):
                del d[field]
            d["original_episodes"] = list(self.original_episodes)
        return d


_STANDARD = TrainConfig()


__all__ = [
    "MAX_EPISODE_STEPS",
    "MAX_TRAIN_EPISODES",
    "MAX_TRAIN_PLACEMENTS",
    "ORIGINAL_EPISODES",
    "ORIGINAL_MAX_STEPS",
    "ORIGINAL_SCHEDULES",
    "ORIGINAL_SIZE",
    "PROCEDURES",
    "SCHEDULES",
    "OriginalSchedule",
    "TrainConfig",
]
