"""Compiled batched rollouts over many trials."""

from modarb.engine.rollout import TrialResults, plan, record_trial, run_trials, warm_up

__all__ = ["TrialResults", "plan", "record_trial", "run_trials", "warm_up"]
