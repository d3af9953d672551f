"""Modular inverse RL: which module weights and discounts explain a recorded behaviour.

Reads a demonstrations file (:mod:`modarb.demos`) and a module set, rebuilds every decision's
module instances as :class:`~modarb.arbitration.agent.ModularAgent` does
(:mod:`~modarb.irl.features`), and fits by maximum likelihood the per-class weights -- and,
optionally, each class's discount, its Q solved exactly on the class's own MDP
(:mod:`~modarb.irl.module_mdp`) -- under Module Combination's softmax
(:mod:`~modarb.irl.run`, :mod:`~modarb.irl.fit`), with intervals and cross-validation;
:mod:`~modarb.irl.compare` ranks the arbitrator families as behaviour models. docs/irl.md
describes the model and its conventions.
"""

from modarb.irl.fit import FitConfig, FitResult
from modarb.irl.run import SCALE_CONVENTION, fit_demos, recorded_truth, setup

__all__ = ["SCALE_CONVENTION", "FitConfig", "FitResult", "fit_demos", "recorded_truth", "setup"]
