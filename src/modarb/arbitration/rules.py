"""How the agent perceives and decides under a rule set: vision and the arbitrators' tie rules.

The world's rules are :class:`~modarb.domain.rules.WorldRules`; these are the agent's side of
the same two rule sets. ``"standard"`` is the thesis's text as modarb reads it: ties uniform,
every object seen. ``"original"`` is what the code behind the thesis's result tables did
(docs/arbitrators.md gives each rule with its source): greedy choices break ties by
sequential coin flips, Module Selection's tied instances go to the later one in the order
prizes, obstacles, predator, and its choice passes through a softmax over the scores
``[10 on the winner's action, 0 elsewhere]``; the predator is seen within 3 cells, prizes and
obstacles within 9.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

from modarb._named import named_value
from modarb.domain.rng import TIE_RULES

SELECTION_TIES = ("uniform", "last")
VISION_PLANES = ("obstacle", "predator", "prize")
"""Order of :attr:`AgentRules.vision` and of the engine's stacked class tables: modarb's
canonical instance order."""


class ArbParams(NamedTuple):
    """The arbitrators' rule codes, as compiled code takes them."""

    tie: int
    """Tie rule of greedy choices: index into :data:`~modarb.domain.rng.TIE_RULES`."""
    selection_tie: int
    """0: tied instances drawn uniformly; 1: the last in the order prizes, obstacles,
    predator (row-major within a class)."""
    selection_score: float
    """Score of the winner's action in selection's softmax (used when its tau > 0)."""


@dataclass(frozen=True)
class AgentRules:
    """The agent's rules: tie rules, selection's choice and, optionally, a vision override."""

    tie: str = "uniform"
    """'uniform': tied greedy actions (an instance's, voting's totals, a greedy combination)
    are drawn uniformly; 'coin': by the original's sequential coin flips (the last tied
    action 1/2, the one before 1/4, ...)."""
    selection_tie: str = "uniform"
    """Module Selection's tied instances: 'uniform', or 'last' in the order prizes,
    obstacles, predator (the original's)."""
    selection_score: float = 10.0
    """With tau > 0 Module Selection draws from the softmax of ``[score on the winner's
    action, 0 elsewhere] / tau`` (the original: 10, at tau 1)."""
    vision: tuple[int | None, int | None, int | None] | None = None
    """Vision of the obstacle, predator and prize classes, overriding the module classes'
    own (``None``: each class's :attr:`~modarb.modules.classes.ModuleClass.vision`)."""
    tau: tuple[tuple[str, float], ...] = ()
    """Default temperatures by arbitrator under these rules (others keep their own)."""

    def __post_init__(self) -> None:
        for name, allowed in (("tie", TIE_RULES), ("selection_tie", SELECTION_TIES)):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"{name} must be one of {', '.join(allowed)}; got {getattr(self, name)!r}"
                )
        s = self.selection_score
        if isinstance(s, bool) or not isinstance(s, int | float) or not math.isfinite(s):
            raise ValueError(f"selection_score must be a finite number, got {s!r}")
        object.__setattr__(self, "selection_score", float(s))
        if self.vision is not None:
            v = tuple(self.vision)
            if len(v) != 3 or any(
                x is not None and (isinstance(x, bool) or not isinstance(x, int) or x < 0)
                for x in v
            ):
                raise ValueError(
                    "vision must be None or three entries (obstacle, predator, prize), each "
                    f"None or an integer >= 0; got {self.vision!r}"
                )
            object.__setattr__(self, "vision", v)
        object.__setattr__(self, "tau", tuple((str(k), float(t)) for k, t in self.tau))

    def params(self) -> ArbParams:
        return ArbParams(
            TIE_RULES.index(self.tie),
            SELECTION_TIES.index(self.selection_tie),
            self.selection_score,
        )

    def default_tau(self, arbitrator: str) -> float | None:
        """This rule set's default temperature for ``arbitrator`` (``None``: its own)."""
        return dict(self.tau).get(arbitrator)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["vision"] = None if self.vision is None else list(self.vision)
        d["tau"] = dict(self.tau)
        return d


AGENT_RULES: dict[str, AgentRules] = {
    "standard": AgentRules(),
    "original": AgentRules(
        tie="coin",
        selection_tie="last",
        selection_score=10.0,
        vision=(9, 3, 9),
        tau=(("combination", 1.0), ("selection", 1.0), ("voting", 0.0)),
    ),
}
"""The agent's side of the rule sets of :data:`modarb.domain.rules.RULE_SETS`."""


def agent_rules(value: object, field: str = "agent_rules") -> AgentRules:
    """``value`` as :class:`AgentRules`: a rule set's name, an ``AgentRules``, or a mapping
    of its fields (optionally with ``"base"``, a rule set's name); ``ValueError`` otherwise."""
    return named_value(value, AGENT_RULES, AgentRules, field)
