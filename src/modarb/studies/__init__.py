"""Studies: workflows that run experiments and then write their analysis.

Each study runs trials (the engine, sweeps, the exact solver, the in-task learners), stores
what they computed, and calls :mod:`modarb.analysis` to read the stored results back into
tables, figures and reports. This is the one layer above ``analysis``; ``analysis`` itself
only reads.

* :mod:`modarb.studies.reproduce`: ``modarb reproduce`` (the thesis as it was run, modarb's
  training, the text's rules, the ablation, the voting replay and the overview report);
* :mod:`modarb.studies.optimal_gap`: ``modarb optimal-gap`` (arbitrators against the exact
  optimum on small worlds);
* :mod:`modarb.studies.refinement`: ``modarb refine-study`` (on-policy refinement, before
  and after, per arbitrator).
"""
