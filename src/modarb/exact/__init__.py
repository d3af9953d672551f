"""Exact solutions of small fixed maps: the full MDP, its optimum, and a flat learner.

:mod:`modarb.exact.mdp` builds the MDP over (agent cell, predator cell, prizes left) from the
rules of :mod:`modarb.domain.rules` and solves it by backward induction;
:mod:`modarb.exact.flat` runs tabular Q-learning on the same full state with the real
``rules.step``. This package imports :mod:`modarb.domain` and :mod:`modarb.modules` only.
"""

from modarb.exact.mdp import Model, Solution, Values, build_model, evaluate, solve

__all__ = ["Model", "Solution", "Values", "build_model", "evaluate", "solve"]
