"""Baselines beside the modular agents: what a user who does not know modular RL would train.

:mod:`modarb.baselines.deep` trains a flat deep RL agent (Stable-Baselines3 PPO or DQN) on
``modarb/PredatorPrize-v0`` through the egocentric encoding of
:mod:`modarb.baselines.encoding`, and evaluates it on a sweep's own maps and seeds, so its
rows join the arbitrators' in the report. :mod:`modarb.baselines.trust` decides which model files
may be loaded. What the modules cost to train, for the report's cost table, is
:mod:`modarb.modules.cost`.

In the import flow this package sits between ``analysis`` (which may import it) and
``experiments``. Stable-Baselines3 and PyTorch (``pip install "modarb[baselines]"``) are
imported only when a model is trained or loaded.
"""
