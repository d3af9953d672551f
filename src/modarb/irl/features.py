"""Per-decision, per-class features of recorded demonstrations: what each module class argued.

For decision ``i`` and module class ``c``, ``F_c(i, a) = sum over the instances of class c of
Q_c(s_inst, a)``, the instances and their relative states built exactly as
:meth:`ModularAgent._instances <modarb.arbitration.agent.ModularAgent>` builds them from the
observation: every object on the class's plane is an instance, unless the agent rules' vision
(or, without one, the class's own) puts it out of sight; its table row is
:func:`~modarb.modules.relstate.offset_row`'s, from :func:`~modarb.modules.relstate.index_lut`.

The instances are kept as one table (:class:`Instances`), so that a feature for any table
(the trained one, one weighted, one solved for another discount) is one sparse product:
``F_c = N_c @ table``, where ``N_c[i, s]`` counts class ``c``'s instances in state ``s`` at
decision ``i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from modarb.arbitration.agent import INSTANCE_ORDER, ORIGINAL_ORDER
from modarb.arbitration.rules import AgentRules
from modarb.demos.format import Demos, DemosError
from modarb.domain.rules import ACTION_DC, ACTION_DR, N_ACTIONS
from modarb.engine.rollout import resolve_rules
from modarb.modules.artifact import ModuleSet
from modarb.modules.relstate import index_lut


@dataclass(frozen=True)
class Instances:
    """Every module instance of every decision of a demonstrations file (``K`` instances,
    ``n`` decisions, ``C`` classes). Shapes in the field comments."""

    classes: tuple[str, ...]
    """The module classes, in the modules' order (index ``c`` below)."""
    n: int
    """Decisions."""
    n_states: int
    """Rows of a class's table: ``(2M - 1)**2`` for modules trained at size ``M``."""
    decision: np.ndarray
    """``int64[K]``: the decision each instance belongs to (ascending)."""
    cls: np.ndarray
    """``int64[K]``: its class's index."""
    row: np.ndarray
    """``int64[K]``: its table row (the relative state)."""
    rank: np.ndarray
    """``int64[K]``: its rank within its decision in the original order (prizes, obstacles,
    predator; row-major within a plane), for Module Selection's 'last' tie rule."""
    dist: np.ndarray
    """``int64[K, 4]``: Manhattan distance from the cell each action takes the agent to
    (a move off the grid stays) to the object: the original driving code's ``d(a)``."""
    action: np.ndarray
    """``int64[n]``: the demonstrated actions."""
    episode: np.ndarray
    """``int64[n]``: each decision's episode."""
    agent_rules: AgentRules
    """The agent's rules the instances were built under (vision, tie rules)."""

    def counts(self, c: int) -> sp.csr_matrix:
        """``N_c``: ``float64[n, n_states]`` sparse, instances of class ``c`` per decision and
        state."""
        keep = self.cls == c
        ones = np.ones(int(keep.sum()))
        return sp.csr_matrix(
            (ones, (self.decision[keep], self.row[keep])), shape=(self.n, self.n_states)
        )

    def features(self, tables: dict[str, np.ndarray]) -> np.ndarray:
        """``float64[C, 4, n]``: ``F_c(i, a)`` at ``[c, a, i]`` for the per-class tables
        ``tables`` (``float64[n_states, 4]`` each)."""
        out = np.zeros((len(self.classes), N_ACTIONS, self.n))
        for c, name in enumerate(self.classes):
            out[c] = (self.counts(c) @ np.asarray(tables[name], dtype=np.float64)).T
        return out


def check_against(demos: Demos, modules: ModuleSet, where: object) -> tuple[int, object]:
    """Refuse (:class:`~modarb.demos.format.DemosError` naming ``where``) demonstrations that
    the modules cannot explain: a world of another size than the modules were trained at, more
    than one rule set in one file, or class weights for classes the modules lack. Returns the
    world's size and its rule set."""
    sizes = sorted({s.world.size for s in demos.settings})
    if sizes != [modules.size]:
        raise DemosError(
            f"{where}: the demonstrations play a world of size {', '.join(map(str, sizes))}, and "
            f"the modules were trained at size {modules.size} (record or train at one size)"
        )
    rules = {s.world.rules for s in demos.settings}
    if len(rules) != 1:
        names = sorted(r.name for r in rules)
        raise DemosError(
            f"{where}: the episodes play {len(rules)} rule sets ({', '.join(names)}); one fit "
            "needs one rule set (the agent's vision and tie rules follow it)"
        )
    for e, s in enumerate(demos.settings):
        unknown = sorted(set(s.class_weights or {}) - set(modules.names))
        if unknown:
            raise DemosError(
                f"{where}: episode {e} weights the class(es) {', '.join(unknown)}, which the "
                f"modules lack (they have {', '.join(modules.names)})"
            )
    if not modules.classes:
        raise DemosError(f"{where}: the modules hold no class")
    _impossible(demos, modules.size, where)
    return modules.size, next(iter(rules))


def _impossible(demos: Demos, m: int, where: object) -> None:
    """Refuse decisions in states no episode reaches: the agent on the predator's cell (a
    capture ends the episode first) or, after the first step, on a prize (entering a prize's
    cell collects it; a map drawn cell by cell may start the agent on one)."""
    n = len(demos)
    step = np.arange(n) - np.repeat(demos.starts[:-1], np.diff(demos.starts))
    same = np.flatnonzero((demos.agent == demos.predator).all(axis=1))
    cell = demos.agent[:, 0] * m + demos.agent[:, 1]
    owner = np.repeat(np.arange(n), np.diff(demos.prize_offsets))
    on_prize = np.unique(owner[(demos.prize_cells == cell[owner]) & (step[owner] > 0)])
    problems = (
        (same, "the agent is on the predator's cell"),
        (on_prize, "the agent stands on a prize it would have collected"),
    )
    for bad, what in problems:
        if len(bad):
            i = int(bad[0])
            e = int(np.searchsorted(demos.starts, i, side="right") - 1)
            raise DemosError(
                f"{where}: episode {e} step {int(step[i])}: {what} (a state that cannot occur)"
            )


def build_instances(
    demos: Demos, modules: ModuleSet, where: object = "demonstrations"
) -> Instances:
    """The instances of every decision of ``demos`` (checked by :func:`check_against`)."""
    m, world_rules = check_against(demos, modules, where)
    _, agent = resolve_rules(demos.settings[0].world, None, None)
    assert world_rules == demos.settings[0].world.rules
    lut = index_lut(m, modules.size, "clip")
    off = (lut.shape[0] - 1) // 2
    n = len(demos)
    idx = np.arange(n, dtype=np.int64)
    objects = {
        "obstacle": (np.repeat(idx, np.diff(demos.obstacle_offsets)), demos.obstacle_cells),
        "predator": (idx, demos.predator[:, 0] * m + demos.predator[:, 1]),
        "prize": (np.repeat(idx, np.diff(demos.prize_offsets)), demos.prize_cells),
    }
    ar, ac = demos.agent[:, 0], demos.agent[:, 1]
    # The cell each action takes the agent to (rules.move: off the grid stays).
    nr = ar[:, None] + ACTION_DR[None, :]
    nc = ac[:, None] + ACTION_DC[None, :]
    off_grid = (nr < 0) | (nr >= m) | (nc < 0) | (nc >= m)
    nr = np.where(off_grid, ar[:, None], nr)
    nc = np.where(off_grid, ac[:, None], nc)
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("dec", "cls", "row", "key", "dist")}
    for k, plane in enumerate(INSTANCE_ORDER):
        owner, cells = objects[plane]
        orow, ocol = cells // m, cells % m
        dr, dc = orow - ar[owner], ocol - ac[owner]
        for cls in modules.on_plane(plane):
            v = agent.vision[k] if agent.vision is not None else cls.vision
            seen = (
                np.ones(len(owner), dtype=bool)
                if v is None
                else ((np.abs(dr) <= v) & (np.abs(dc) <= v))
            )
            o = owner[seen]
            parts["dec"].append(o)
            parts["cls"].append(np.full(len(o), modules.names.index(cls.name), dtype=np.int64))
            parts["row"].append(lut[dr[seen] + off, dc[seen] + off].astype(np.int64))
            # Original order: plane rank first, then the order of appearance.
            parts["key"].append(np.full(len(o), ORIGINAL_ORDER.index(plane), dtype=np.int64))
            parts["dist"].append(
                np.abs(nr[o] - orow[seen, None]) + np.abs(nc[o] - ocol[seen, None])
            )
    dec = np.concatenate(parts["dec"]) if parts["dec"] else np.zeros(0, dtype=np.int64)
    cls_i = np.concatenate(parts["cls"]) if parts["cls"] else np.zeros(0, dtype=np.int64)
    row = np.concatenate(parts["row"]) if parts["row"] else np.zeros(0, dtype=np.int64)
    key = np.concatenate(parts["key"]) if parts["key"] else np.zeros(0, dtype=np.int64)
    dist = (
        np.concatenate(parts["dist"]).astype(np.int64)
        if parts["dist"]
        else np.zeros((0, N_ACTIONS), dtype=np.int64)
    )
    # Group by decision, keeping the canonical order within one (a stable sort).
    order = np.argsort(dec, kind="stable")
    dec, cls_i, row, key, dist = dec[order], cls_i[order], row[order], key[order], dist[order]
    appear = np.arange(len(dec))
    by_rank = np.lexsort((appear, key, dec))
    rank = np.empty(len(dec), dtype=np.int64)
    starts = np.searchsorted(dec[by_rank], dec[by_rank], side="left")
    rank[by_rank] = np.arange(len(dec)) - starts
    return Instances(
        classes=modules.names,
        n=n,
        n_states=modules.tables[modules.names[0]].shape[0],
        decision=dec,
        cls=cls_i,
        row=row,
        rank=rank,
        dist=dist,
        action=demos.action.astype(np.int64),
        episode=demos.episode_index,
        agent_rules=agent,
    )
