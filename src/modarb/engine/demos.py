"""Demonstrations recorded at engine speed: the compiled engine plays each trial with its
recorder on, and the rules core rebuilds every decision's world from the actions in one
compiled loop (:func:`modarb.demos.replay.replay_many`), so a recorded episode is exactly
the engine's trial, the env's episode and its own replay."""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np
import pyarrow as pa

from modarb.demos.format import DemoEpisode, EpisodeSettings, from_table
from modarb.demos.replay import replay_many
from modarb.domain.config import WorldConfig
from modarb.domain.layout import Map
from modarb.engine.rollout import _settings, plan, trajectories
from modarb.modules.artifact import ModuleSet


def record_demos_table(
    modules: ModuleSet,
    arbitrator: str,
    seeds,
    p_obstacle=None,
    p_chase=None,
    world: WorldConfig | None = None,
    tau: float | None = None,
    class_weights: Mapping[str, float] | None = None,
    rules: object = None,
    layout: Map | None = None,
    source: str | None = None,
    session: str | None = None,
) -> pa.Table:
    """The demonstrations table (:data:`~modarb.demos.format.SCHEMA`, episodes numbered
    from 0) of the engine's trials ``seeds`` under ``arbitrator``; arguments as in
    :func:`~modarb.engine.rollout.run_trials`. Trial ``s`` draws its map and predator from
    seed ``s`` and its agent from the same seed's agent stream (recorded as ``seed`` and
    ``agent_seed``). ``source`` defaults to ``"arbitrator"`` for the built-ins and
    ``"plugin"`` for registered arbitrators with a compiled decision.

    The rules' rebuild of every episode is checked against the engine's own trajectory
    (positions after every step): a difference is a ``RuntimeError``, never a silent row."""
    from modarb.arbitration import get_arbitrator

    arb = get_arbitrator(arbitrator)
    p = plan(modules, arbitrator, world, tau, rules=rules, class_weights=class_weights)
    if layout is not None and p_obstacle is not None:
        raise ValueError("p_obstacle must be left out when a layout is given (the map is fixed)")
    seeds, po, pc = _settings(seeds, p_obstacle, p_chase, p.world)
    if layout is not None:
        po = np.full(len(seeds), p.world.p_obstacle)
    weights = {k: float(v) for k, v in (class_weights or {}).items()}
    template = EpisodeSettings(
        source=source or ("arbitrator" if arb.builtin else "plugin"),
        policy=arb.name,
        seed=0,
        world=p.world,
        layout=None if layout is None else layout.to_text(),
        tau=p.tau,
        class_weights=weights or None,
        modules=modules.checksum,
        session=session,
    )
    actions, after, lengths = [], [], np.zeros(len(seeds), dtype=np.int64)
    for i, rec in enumerate(trajectories(p, seeds, po, pc, layout)):
        actions.append(rec[:, 0].copy())
        after.append(rec[:-1, 1:5].copy())
        lengths[i] = len(rec)
    table = replay_many(
        template, seeds, po, pc, np.concatenate(actions) if actions else np.zeros(0, np.int64),
        lengths, agent_seeds=seeds,
    )  # fmt: skip
    _check_against_engine(table, after, lengths, seeds)
    return table


def _check_against_engine(table: pa.Table, after: list, lengths: np.ndarray, seeds) -> None:
    pos = np.stack(
        [table.column(n).to_numpy() for n in ("agent_row", "agent_col", "predator_row",
                                             "predator_col")], axis=1,
    ).astype(np.int64)  # fmt: skip
    starts = np.concatenate([[0], np.cumsum(lengths)])
    for i, rows in enumerate(after):
        if not np.array_equal(pos[starts[i] + 1 : starts[i + 1]], rows):
            raise RuntimeError(
                f"trial {int(seeds[i])}: the engine's trajectory and the rules' replay of its "
                "actions differ (a defect: please report it)"
            )


def record_demos(*args, **kwargs) -> Iterator[DemoEpisode]:
    """:func:`record_demos_table`'s episodes as :class:`~modarb.demos.format.DemoEpisode`
    objects (same arguments)."""
    demos = from_table(record_demos_table(*args, **kwargs), "recorded demonstrations")
    return demos.episodes()


__all__ = ["record_demos", "record_demos_table"]
