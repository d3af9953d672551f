"""The demonstrations layout: one Parquet file, one row per decision (docs/demos.md).

A row holds the world as the decider saw it before acting (agent, predator, the prizes left,
the obstacles), the action taken, the step's reward and how the step ended, who chose the
action, and the episode's settings (the world's parameters and rule set, the seeds, the
source of the behaviour). Everything needed to rebuild every module instance's relative
state is in the row itself; everything needed to replay the episode exactly is its seed,
its settings and its actions (:func:`modarb.demos.replay.verify`).

Files are written whole, atomically (:func:`modarb._atomic.atomic_write`), after each
finished episode or batch of episodes: a reader sees finished episodes only, and an
interrupted recorder loses at most the episodes it had not yet flushed. A lock beside the
file (``.NAME.lock``, :func:`fcntl.flock`) refuses a second writer of the same file.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from modarb._atomic import atomic_write, try_lock
from modarb._version import __version__
from modarb.domain.config import WorldConfig, check_finite
from modarb.domain.layout import parse_layout
from modarb.domain.rng import check_seed
from modarb.domain.rules import N_ACTIONS, RULE_SETS, world_rules

FORMAT = "modarb-demos/1"
"""The layout's name and version, in the file's Parquet metadata (key ``modarb``)."""
SOURCES = ("arbitrator", "plugin", "baseline", "person", "policy")
"""What produced an episode: a built-in arbitrator, a registered (plugin) arbitrator, a deep
RL baseline, a person at the keyboard, or any other policy (a user's script)."""
MAX_FILE_BYTES = 2 * 1024**3
"""Largest demonstrations file read (2 GiB, about 50 M decisions): larger ones are refused
before anything is read."""

DECISION_COLUMNS: dict[str, pa.DataType] = {
    "episode": pa.int64(),
    "step": pa.int32(),
    "agent_row": pa.int16(),
    "agent_col": pa.int16(),
    "predator_row": pa.int16(),
    "predator_col": pa.int16(),
    "prizes": pa.list_(pa.int16()),
    "obstacles": pa.list_(pa.int16()),
    "action": pa.int8(),
    "reward": pa.float64(),
    "terminated": pa.bool_(),
    "truncated": pa.bool_(),
    "captured": pa.bool_(),
    "success": pa.bool_(),
    "actor": pa.string(),
    "advice_shown": pa.bool_(),
}
"""Per decision: the episode's index in the file, the step (0 = the first decision), the
positions before the decision, the cells ``row * size + col`` of the prizes left and of the
obstacles, the action (0 Up, 1 Down, 2 Left, 3 Right), the reward of the step it started,
whether that step ended the episode (``terminated``: capture or last prize; ``truncated``:
the step limit; ``captured`` and ``success`` say which), who chose the action (``"person"`` or an arbitrator's name: a person may
hand single steps to an arbitrator), and whether advice was on screen."""
SETTING_COLUMNS: dict[str, pa.DataType] = {
    "source": pa.string(),
    "policy": pa.string(),
    "seed": pa.int64(),
    "agent_seed": pa.int64(),
    "size": pa.int16(),
    "p_prize": pa.float64(),
    "p_obstacle": pa.float64(),
    "p_chase": pa.float64(),
    "max_steps": pa.int32(),
    "r_prize": pa.float64(),
    "r_obstacle": pa.float64(),
    "r_predator": pa.float64(),
    "rules": pa.string(),
    "layout": pa.string(),
    "tau": pa.float64(),
    "class_weights": pa.string(),
    "modules": pa.string(),
    "session": pa.string(),
}
"""Per episode (the same on each of its rows): :class:`EpisodeSettings`."""
NULLABLE = frozenset({"agent_seed", "layout", "tau", "class_weights", "modules", "session"})
SCHEMA = pa.schema(
    [pa.field(n, t, nullable=n in NULLABLE) for n, t in {**DECISION_COLUMNS, **SETTING_COLUMNS}.items()]
)


class DemosError(ValueError):
    """A demonstrations file that cannot be used: the message names the file and the problem."""


def _rules_text(world: WorldConfig) -> str:
    name = world.rules.name
    return name if name in RULE_SETS else json.dumps(world.rules.to_dict(), sort_keys=True)


def _rules_value(text: str) -> object:
    return json.loads(text) if text.startswith("{") else text


@dataclass(frozen=True)
class EpisodeSettings:
    """How one episode was played: its world, its seeds and what produced it."""

    source: str
    """One of :data:`SOURCES`."""
    policy: str
    """The behaviour's name: the arbitrator's (``"combination"``), the baseline's
    (``"ppo"``), ``"person"``, or a script's own label."""
    seed: int
    """The world's seed: the map (unless :attr:`layout`) and the predator's draws, as
    ``env.reset(seed=seed)``."""
    world: WorldConfig
    """The world's parameters and rule set for this episode (its ``p_obstacle`` and
    ``p_chase`` are the episode's own)."""
    agent_seed: int | None = None
    """The agent's seed (a modular agent's ``ModularAgent(seed=...)``), if it drew."""
    layout: str | None = None
    """The fixed map as layout text, when the episode did not draw one from :attr:`seed`."""
    tau: float | None = None
    """The arbitrator's temperature, if any."""
    class_weights: Mapping[str, float] | None = None
    """Per-class weights of the modules' Q values (:meth:`ModuleSet.weighted`), if any."""
    modules: str | None = None
    """Checksum of the modules the agent (or the advice) used, if any."""
    session: str | None = None
    """A free label: the recording session (its settings as JSON, a participant's code)."""

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise ValueError(f"source must be one of {', '.join(SOURCES)}; got {self.source!r}")
        if not isinstance(self.policy, str) or not self.policy:
            raise ValueError(f"policy must be a non-empty name, got {self.policy!r}")
        object.__setattr__(self, "seed", check_seed(self.seed))
        if self.agent_seed is not None:
            object.__setattr__(self, "agent_seed", check_seed(self.agent_seed, "agent_seed"))
        if not isinstance(self.world, WorldConfig):
            raise ValueError(f"world must be a WorldConfig, got {type(self.world).__name__}")
        if self.layout is not None:
            text = parse_layout(self.layout, size=self.world.size).to_text()
            object.__setattr__(self, "layout", text)
        else:
            self.world.require_random_maps()
        if self.tau is not None:
            object.__setattr__(self, "tau", check_finite(self.tau, "tau"))
        if self.class_weights is not None:
            cw = {str(k): check_finite(v, f"class_weights[{k}]") for k, v in self.class_weights.items()}
            object.__setattr__(self, "class_weights", cw)

    def row(self) -> dict[str, Any]:
        """The setting columns of this episode's rows."""
        w = self.world
        return {
            "source": self.source,
            "policy": self.policy,
            "seed": self.seed,
            "agent_seed": self.agent_seed,
            "size": w.size,
            "p_prize": w.p_prize,
            "p_obstacle": w.p_obstacle,
            "p_chase": w.p_chase,
            "max_steps": w.max_steps,
            "r_prize": w.r_prize,
            "r_obstacle": w.r_obstacle,
            "r_predator": w.r_predator,
            "rules": _rules_text(w),
            "layout": self.layout,
            "tau": self.tau,
            "class_weights": None
            if self.class_weights is None
            else json.dumps(dict(self.class_weights), sort_keys=True),
            "modules": self.modules,
            "session": self.session,
        }

    @classmethod
    def from_row(cls, row: Mapping[str, Any]) -> EpisodeSettings:
        """The settings of one row (``ValueError`` naming the field if one is invalid)."""
        world = WorldConfig(
            size=int(row["size"]),
            p_prize=float(row["p_prize"]),
            p_obstacle=float(row["p_obstacle"]),
            p_chase=float(row["p_chase"]),
            max_steps=int(row["max_steps"]),
            r_prize=float(row["r_prize"]),
            r_obstacle=float(row["r_obstacle"]),
            r_predator=float(row["r_predator"]),
            rules=world_rules(_rules_value(str(row["rules"]))),
        )
        cw = row.get("class_weights")
        if cw is not None:
            try:
                cw = json.loads(cw)
            except json.JSONDecodeError:
                raise ValueError(f"class_weights is not JSON: {cw[:60]!r}") from None
            if not isinstance(cw, dict):
                raise ValueError("class_weights must be a JSON object of class: weight")
        return cls(
            source=str(row["source"]),
            policy=str(row["policy"]),
            seed=int(row["seed"]),
            world=world,
            agent_seed=None if row.get("agent_seed") is None else int(row["agent_seed"]),
            layout=row.get("layout"),
            tau=None if row.get("tau") is None else float(row["tau"]),
            class_weights=cw,
            modules=row.get("modules"),
            session=row.get("session"),
        )


@dataclass(frozen=True)
class DemoEpisode:
    """One finished episode: its settings and, per decision ``t`` (``T`` decisions), the
    world before it and what followed. Shapes in the field comments."""

    settings: EpisodeSettings
    agent: np.ndarray
    """``int16[T, 2]``: the agent's (row, col) before each decision."""
    predator: np.ndarray
    """``int16[T, 2]``: the predator's (row, col) before each decision."""
    prize_counts: np.ndarray
    """``int64[T]``: prizes left before each decision."""
    prize_cells: np.ndarray
    """``int16[sum(prize_counts)]``: their cells ``row * size + col``, decision by decision,
    ascending within one."""
    obstacle_cells: np.ndarray
    """``int16[K]``: the obstacles' cells (they never change within an episode)."""
    action: np.ndarray
    """``int8[T]``: the actions taken."""
    reward: np.ndarray
    """``float64[T]``: each step's reward."""
    terminated: np.ndarray
    """``bool[T]``: the step ended the episode by capture or success (only the last may)."""
    truncated: np.ndarray
    """``bool[T]``: the step hit the step limit (only the last may)."""
    captured: np.ndarray
    """``bool[T]``: the step was a capture (only the last may)."""
    success: np.ndarray
    """``bool[T]``: the step collected the last prize (only the last may)."""
    actor: tuple[str, ...] = ()
    """Who chose each action (default: :attr:`EpisodeSettings.policy` for every step)."""
    advice_shown: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """``bool[T]``: whether advice was on screen (default: never)."""

    def __post_init__(self) -> None:
        n = len(self.action)
        if n == 0:
            raise ValueError("an episode needs at least one decision")
        if not self.actor:
            object.__setattr__(self, "actor", (self.settings.policy,) * n)
        if len(self.advice_shown) == 0:
            object.__setattr__(self, "advice_shown", np.zeros(n, dtype=bool))
        for name in ("agent", "predator", "prize_counts", "reward", "terminated", "truncated",
                     "captured", "success", "advice_shown"):  # fmt: skip
            if len(getattr(self, name)) != n:
                raise ValueError(f"episode {name} has {len(getattr(self, name))} rows, not {n}")
        if len(self.actor) != n:
            raise ValueError(f"episode actor has {len(self.actor)} rows, not {n}")
        if int(np.sum(self.prize_counts)) != len(self.prize_cells):
            raise ValueError("episode prize_cells do not add up to prize_counts")

    @property
    def n_steps(self) -> int:
        return len(self.action)

    @property
    def outcome(self) -> str:
        """``"success"`` (every prize collected; under the original rules a capture step
        that takes the last prize is one), ``"captured"`` or ``"truncated"``."""
        if self.success[-1]:
            return "success"
        return "captured" if self.captured[-1] else "truncated"

    def table(self, index: int) -> pa.Table:
        """The episode's rows as a table of :data:`SCHEMA`, numbered ``index``."""
        n = self.n_steps
        offsets = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(self.prize_counts, out=offsets[1:])
        k = len(self.obstacle_cells)
        return decisions_table(
            lengths=np.array([n]),
            first_episode=index,
            agent=self.agent,
            predator=self.predator,
            prize_offsets=offsets,
            prize_cells=self.prize_cells,
            obstacle_offsets=np.arange(n + 1, dtype=np.int64) * k,
            obstacle_cells=np.tile(np.asarray(self.obstacle_cells, dtype=np.int16), n),
            action=self.action,
            reward=self.reward,
            terminated=self.terminated,
            truncated=self.truncated,
            captured=self.captured,
            success=self.success,
            actor=pa.array(list(self.actor), pa.string()),
            advice_shown=self.advice_shown,
            settings={k_: [v] for k_, v in self.settings.row().items()},
        )


def _per_episode(values: Sequence[Any], kind: pa.DataType, lengths, owner) -> pa.Array:
    """One column of per-episode values repeated over each episode's decisions."""
    if isinstance(values, np.ndarray):
        return pa.array(np.repeat(values, lengths), kind)
    first = values[0]
    if all(v == first for v in values) and (first is None) == all(v is None for v in values):
        n = int(np.sum(lengths))
        return pa.nulls(n, kind) if first is None else pa.repeat(pa.scalar(first, kind), n)
    return pa.array(values, kind).take(pa.array(owner))


def decisions_table(
    lengths: np.ndarray,
    first_episode: int,
    agent: np.ndarray,
    predator: np.ndarray,
    prize_offsets: np.ndarray,
    prize_cells: np.ndarray,
    obstacle_offsets: np.ndarray,
    obstacle_cells: np.ndarray,
    action: np.ndarray,
    reward: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    captured: np.ndarray,
    success: np.ndarray,
    actor: pa.Array,
    advice_shown: np.ndarray,
    settings: Mapping[str, Sequence[Any]],
) -> pa.Table:
    """The table of :data:`SCHEMA` for ``E = len(lengths)`` episodes of ``lengths[e]``
    decisions, numbered from ``first_episode``: per-decision columns flat (``n = sum(lengths)``
    rows; list columns as offsets ``int[n + 1]`` and values), ``settings`` one value per
    episode for each of :data:`SETTING_COLUMNS` (see :meth:`EpisodeSettings.row`). The one
    place that lays out a demonstrations table."""
    lengths = np.asarray(lengths, dtype=np.int64)
    n = int(lengths.sum())
    e = len(lengths)
    start = np.repeat(np.cumsum(lengths) - lengths, lengths)
    owner = np.repeat(np.arange(e), lengths)

    def listed(offsets: np.ndarray, values: np.ndarray) -> pa.Array:
        return pa.ListArray.from_arrays(
            pa.array(np.asarray(offsets, dtype=np.int32)),
            pa.array(np.asarray(values, dtype=np.int16)),
        )

    cols: dict[str, Any] = {
        "episode": (owner + first_episode).astype(np.int64),
        "step": (np.arange(n) - start).astype(np.int32),
        "agent_row": np.asarray(agent[:, 0], dtype=np.int16),
        "agent_col": np.asarray(agent[:, 1], dtype=np.int16),
        "predator_row": np.asarray(predator[:, 0], dtype=np.int16),
        "predator_col": np.asarray(predator[:, 1], dtype=np.int16),
        "prizes": listed(prize_offsets, prize_cells),
        "obstacles": listed(obstacle_offsets, obstacle_cells),
        "action": np.asarray(action, dtype=np.int8),
        "reward": np.asarray(reward, dtype=np.float64),
        "terminated": np.asarray(terminated, dtype=bool),
        "truncated": np.asarray(truncated, dtype=bool),
        "captured": np.asarray(captured, dtype=bool),
        "success": np.asarray(success, dtype=bool),
        "actor": actor,
        "advice_shown": np.asarray(advice_shown, dtype=bool),
    }
    for name, kind in SETTING_COLUMNS.items():
        values = settings[name]
        if len(values) != e:
            raise ValueError(f"settings {name} has {len(values)} values for {e} episodes")
        cols[name] = _per_episode(values, kind, lengths, owner)
    return pa.table({k: cols[k] for k in SCHEMA.names}, schema=SCHEMA)


def _concat(tables: Sequence[pa.Table]) -> pa.Table:
    if not tables:
        return SCHEMA.empty_table()
    return pa.concat_tables(tables).combine_chunks()


def _metadata() -> dict[bytes, bytes]:
    return {b"modarb": json.dumps({"format": FORMAT, "modarb_version": __version__}).encode()}


def write_table(path: str | os.PathLike[str], table: pa.Table) -> Path:
    """Write ``table`` (of :data:`SCHEMA`) to ``path`` atomically, with the format's
    metadata."""
    table = table.replace_schema_metadata(_metadata())
    return atomic_write(path, lambda fh: pq.write_table(table, fh, compression="zstd"))


@dataclass(frozen=True)
class Demos:
    """A demonstrations file read into flat arrays (``n`` decisions, ``E`` episodes), rows
    in file order (episode by episode, step by step). Built by :func:`load_demos`."""

    path: Path | None
    table: pa.Table
    """The file's rows, :data:`SCHEMA`."""
    settings: tuple[EpisodeSettings, ...]
    """``E`` episodes' settings."""
    starts: np.ndarray
    """``int64[E + 1]``: episode ``e`` is rows ``starts[e] .. starts[e + 1] - 1``."""
    agent: np.ndarray
    """``int64[n, 2]``"""
    predator: np.ndarray
    """``int64[n, 2]``"""
    prize_offsets: np.ndarray
    """``int64[n + 1]``: row ``i``'s prizes are ``prize_cells[prize_offsets[i]:prize_offsets[i + 1]]``."""
    prize_cells: np.ndarray
    obstacle_offsets: np.ndarray
    obstacle_cells: np.ndarray
    action: np.ndarray
    """``int64[n]``"""
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    captured: np.ndarray
    success: np.ndarray
    advice_shown: np.ndarray
    actor: np.ndarray
    """``object[n]`` of str."""

    def __len__(self) -> int:
        return len(self.action)

    @property
    def n_episodes(self) -> int:
        return len(self.settings)

    @property
    def episode_index(self) -> np.ndarray:
        """``int64[n]``: each row's episode."""
        return np.repeat(np.arange(self.n_episodes), np.diff(self.starts))

    def episode(self, e: int) -> DemoEpisode:
        """Episode ``e`` as a :class:`DemoEpisode`."""
        if not 0 <= e < self.n_episodes:
            raise IndexError(f"episode must be in 0..{self.n_episodes - 1}, got {e}")
        lo, hi = int(self.starts[e]), int(self.starts[e + 1])
        po = self.prize_offsets
        oo = self.obstacle_offsets
        return DemoEpisode(
            settings=self.settings[e],
            agent=self.agent[lo:hi].astype(np.int16),
            predator=self.predator[lo:hi].astype(np.int16),
            prize_counts=np.diff(po[lo : hi + 1]),
            prize_cells=self.prize_cells[po[lo] : po[hi]].astype(np.int16),
            obstacle_cells=self.obstacle_cells[oo[lo] : oo[lo + 1]].astype(np.int16),
            action=self.action[lo:hi].astype(np.int8),
            reward=self.reward[lo:hi].copy(),
            terminated=self.terminated[lo:hi].copy(),
            truncated=self.truncated[lo:hi].copy(),
            captured=self.captured[lo:hi].copy(),
            success=self.success[lo:hi].copy(),
            actor=tuple(self.actor[lo:hi]),
            advice_shown=self.advice_shown[lo:hi].copy(),
        )

    def episodes(self):
        """Every episode, in order."""
        return (self.episode(e) for e in range(self.n_episodes))

    def grid(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Row ``i``'s world as the rules' ``(state, prize, obstacle)`` arrays
        (:mod:`modarb.domain.rules`; ``state``'s step and prize count filled in)."""
        from modarb.domain.rules import N_STATE

        e = int(np.searchsorted(self.starts, i, side="right") - 1)
        m = self.settings[e].world.size
        state = np.zeros(N_STATE, dtype=np.int64)
        state[0:2] = self.agent[i]
        state[2:4] = self.predator[i]
        prize = np.zeros(m * m, dtype=np.uint8)
        prize[self.prize_cells[self.prize_offsets[i] : self.prize_offsets[i + 1]]] = 1
        obstacle = np.zeros(m * m, dtype=np.uint8)
        obstacle[self.obstacle_cells[self.obstacle_offsets[i] : self.obstacle_offsets[i + 1]]] = 1
        state[4] = int(prize.sum())
        state[5] = i - int(self.starts[e])
        return state, prize.reshape(m, m), obstacle.reshape(m, m)

    def summary(self) -> dict[str, Any]:
        """Counts per source and outcome, for a one-line description."""
        ends = self.starts[1:] - 1
        outcomes = np.where(
            self.success[ends], "success", np.where(self.captured[ends], "captured", "truncated")
        )
        sources = sorted({f"{s.source}:{s.policy}" for s in self.settings})
        return {
            "episodes": self.n_episodes,
            "decisions": len(self),
            "sources": sources,
            "success": int((outcomes == "success").sum()),
            "captured": int((outcomes == "captured").sum()),
            "truncated": int((outcomes == "truncated").sum()),
        }


def _fail(where: object, what: str) -> DemosError:
    return DemosError(f"{where}: {what}")


def _read_table(path: Path) -> pa.Table:
    if not path.exists():
        raise _fail(path, "no such file")
    if not path.is_file():
        raise _fail(path, "is not a regular file")
    size = path.stat().st_size
    if size == 0:
        raise _fail(path, "is empty (no demonstrations)")
    if size > MAX_FILE_BYTES:
        raise _fail(path, f"is {size:,} bytes; at most {MAX_FILE_BYTES:,} are read")
    try:
        pf = pq.ParquetFile(path)
    except (pa.ArrowException, OSError) as exc:
        raise _fail(path, f"is not a Parquet file ({str(exc).splitlines()[0][:120]})") from None
    meta = pf.schema_arrow.metadata or {}
    try:
        tag = json.loads(meta.get(b"modarb", b"{}")).get("format")
    except (json.JSONDecodeError, AttributeError, RecursionError):
        tag = None
    if tag != FORMAT:
        what = "has no" if tag is None else f"has format {tag!r}, not the"
        raise _fail(path, f"{what} modarb demonstrations metadata ({FORMAT}); write it with "
                    "modarb demos, modarb play --human or modarb.demos.RecordDemos")
    names = set(pf.schema_arrow.names)
    missing = [n for n in SCHEMA.names if n not in names]
    if missing:
        raise _fail(path, f"lacks the column(s) {', '.join(missing)} (docs/demos.md)")
    try:
        table = pf.read(columns=SCHEMA.names)
        return table.cast(SCHEMA)
    except (pa.ArrowException, ValueError) as exc:
        raise _fail(path, f"has columns of the wrong type ({str(exc).splitlines()[0][:160]})") from None


def _np(table: pa.Table, name: str) -> np.ndarray:
    col = table.column(name)
    if col.null_count:
        raise ValueError(f"column {name} has {col.null_count} missing values")
    return col.to_numpy()


def _list(table: pa.Table, name: str) -> tuple[np.ndarray, np.ndarray]:
    col = table.column(name).combine_chunks()
    if col.null_count:
        raise ValueError(f"column {name} has {col.null_count} missing values")
    offsets = col.offsets.to_numpy().astype(np.int64)
    values = col.values.to_numpy(zero_copy_only=False).astype(np.int64)
    return offsets - offsets[0], values[offsets[0] : offsets[-1]]


def _ranges(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The indices ``starts[k] .. starts[k] + counts[k] - 1`` for every ``k``, concatenated."""
    total = int(counts.sum())
    base = np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + (np.arange(total) - base)


def from_table(table: pa.Table, where: object = "demonstrations") -> Demos:
    """Check ``table`` (of :data:`SCHEMA`) and read it into :class:`Demos`; every problem is a
    :class:`DemosError` naming ``where``."""
    try:
        return _from_table(table, where)
    except DemosError:
        raise
    except ValueError as exc:
        raise _fail(where, str(exc)) from None


def _from_table(table: pa.Table, where: object) -> Demos:
    n = table.num_rows
    if n == 0:
        raise ValueError("holds no decisions")
    episode = _np(table, "episode").astype(np.int64)
    step = _np(table, "step").astype(np.int64)
    new = np.flatnonzero(np.diff(episode) != 0) + 1
    starts = np.concatenate([[0], new, [n]]).astype(np.int64)
    e_ids = episode[starts[:-1]]
    if not np.array_equal(e_ids, np.arange(len(e_ids))):
        raise ValueError("episodes must be numbered 0, 1, 2, ... in row order")
    first = np.repeat(starts[:-1], np.diff(starts))
    if not np.array_equal(step, np.arange(n) - first):
        bad = int(np.flatnonzero(step != np.arange(n) - first)[0])
        raise ValueError(
            f"episode {int(episode[bad])}: steps must run 0, 1, 2, ... (row {bad} has step "
            f"{int(step[bad])})"
        )
    # Episode settings: constant within each episode.
    setting_rows = table.select(list(SETTING_COLUMNS)).take(pa.array(starts[:-1]))
    for name in SETTING_COLUMNS:
        col = table.column(name)
        firsts = setting_rows.column(name).take(pa.array(np.repeat(np.arange(len(e_ids)), np.diff(starts))))
        same = pc.equal(col, firsts)
        nulls = pc.and_(pc.is_null(col), pc.is_null(firsts))
        ok = pc.or_kleene(same, nulls).fill_null(False)
        if not pc.all(ok).as_py():
            bad = int(np.flatnonzero(~ok.to_numpy(zero_copy_only=False))[0])
            raise ValueError(f"episode {int(episode[bad])}: {name} changes within the episode")
    settings = []
    for e, row in enumerate(setting_rows.to_pylist()):
        try:
            settings.append(EpisodeSettings.from_row(row))
        except (ValueError, TypeError, KeyError) as exc:
            raise ValueError(f"episode {e}: {exc}") from None
    sizes = np.repeat([s.world.size for s in settings], np.diff(starts))
    agent = np.stack([_np(table, "agent_row"), _np(table, "agent_col")], axis=1).astype(np.int64)
    predator = np.stack([_np(table, "predator_row"), _np(table, "predator_col")], axis=1).astype(
        np.int64
    )
    for name, pos in (("agent", agent), ("predator", predator)):
        bad = np.flatnonzero(((pos < 0) | (pos >= sizes[:, None])).any(axis=1))
        if len(bad):
            i = int(bad[0])
            raise ValueError(
                f"episode {int(episode[i])} step {int(step[i])}: {name} at {tuple(pos[i])} is "
                f"outside the {sizes[i]} x {sizes[i]} grid (a state that cannot occur)"
            )
    action = _np(table, "action").astype(np.int64)
    bad = np.flatnonzero((action < 0) | (action >= N_ACTIONS))
    if len(bad):
        i = int(bad[0])
        raise ValueError(
            f"episode {int(episode[i])} step {int(step[i])}: action {int(action[i])} is out of "
            f"range (0 Up, 1 Down, 2 Left, 3 Right)"
        )
    po, pcells = _list(table, "prizes")
    oo, ocells = _list(table, "obstacles")
    for name, off, cells in (("prizes", po, pcells), ("obstacles", oo, ocells)):
        owner = np.repeat(np.arange(n), np.diff(off))
        bad = np.flatnonzero((cells < 0) | (cells >= sizes[owner] ** 2))
        if len(bad):
            i = int(owner[bad[0]])
            raise ValueError(
                f"episode {int(episode[i])} step {int(step[i])}: {name} cell {int(cells[bad[0]])} "
                f"is outside the grid (cells are row * size + col)"
            )
        if len(cells) > 1:
            same_row = owner[1:] == owner[:-1]
            bad = np.flatnonzero(same_row & (cells[1:] <= cells[:-1]))
            if len(bad):
                i = int(owner[bad[0]])
                raise ValueError(
                    f"episode {int(episode[i])} step {int(step[i])}: {name} cells must be "
                    "ascending and distinct"
                )
    # Obstacles never change in an episode, and never share a cell with a prize.
    counts_o = np.diff(oo)
    counts_p = np.diff(po)
    first_o = oo[starts[:-1]]
    e_of = np.repeat(np.arange(len(settings)), np.diff(starts))
    same_count = counts_o == counts_o[starts[:-1]][e_of]
    if not same_count.all():
        raise ValueError(f"episode {int(e_of[~same_count][0])}: the obstacles change within the episode")
    reference = ocells[_ranges(first_o[e_of], counts_o)]
    if not np.array_equal(ocells, reference):
        i = int(np.repeat(np.arange(n), counts_o)[np.flatnonzero(ocells != reference)[0]])
        raise ValueError(f"episode {int(episode[i])}: the obstacles change within the episode")
    width = int(sizes.max()) ** 2
    grid = np.zeros((len(settings), width), dtype=bool)
    c0 = counts_o[starts[:-1]]
    grid[np.repeat(np.arange(len(settings)), c0), ocells[_ranges(first_o, c0)]] = True
    owner_p = np.repeat(np.arange(n), counts_p)
    clash = grid[e_of[owner_p], pcells]
    if clash.any():
        i = int(owner_p[np.flatnonzero(clash)[0]])
        raise ValueError(
            f"episode {int(episode[i])} step {int(step[i])}: a cell holds a prize and an "
            "obstacle (a state that cannot occur)"
        )
    rises = (np.diff(counts_p) > 0) & (e_of[1:] == e_of[:-1])
    if rises.any():
        raise ValueError(
            f"episode {int(e_of[1:][rises][0])}: a prize reappears (prizes never come back)"
        )
    terminated = _np(table, "terminated").astype(bool)
    truncated = _np(table, "truncated").astype(bool)
    captured = _np(table, "captured").astype(bool)
    success = _np(table, "success").astype(bool)
    ends = np.zeros(n, dtype=bool)
    ends[starts[1:] - 1] = True
    for name, flag in (("terminated", terminated), ("truncated", truncated),
                       ("captured", captured), ("success", success)):  # fmt: skip
        bad = np.flatnonzero(flag & ~ends)
        if len(bad):
            i = int(bad[0])
            raise ValueError(
                f"episode {int(episode[i])} step {int(step[i])}: {name} before the episode's "
                "last step"
            )
    bad = np.flatnonzero(ends & ~(terminated | truncated))
    if len(bad):
        raise ValueError(
            f"episode {int(episode[bad[0]])} is unfinished (its last step neither terminated "
            "nor truncated): only finished episodes are recorded"
        )
    reward = _np(table, "reward").astype(np.float64)
    if not np.isfinite(reward).all():
        raise ValueError("column reward holds non-finite values")
    actor = np.asarray(table.column("actor").to_pylist(), dtype=object)
    if any(a is None or a == "" for a in actor):
        raise ValueError("column actor has missing names")
    return Demos(
        path=None if not isinstance(where, Path) else where,
        table=table,
        settings=tuple(settings),
        starts=starts,
        agent=agent,
        predator=predator,
        prize_offsets=po,
        prize_cells=pcells,
        obstacle_offsets=oo,
        obstacle_cells=ocells,
        action=action,
        reward=reward,
        terminated=terminated,
        truncated=truncated,
        captured=captured,
        success=success,
        advice_shown=_np(table, "advice_shown").astype(bool),
        actor=actor,
    )


def load_demos(path: str | os.PathLike[str]) -> Demos:
    """Read and check a demonstrations file; :class:`DemosError` (a ``ValueError``) names the
    file and the first problem: not Parquet, missing columns, no rows, an action out of
    range, a state that cannot occur, settings that change within an episode, ..."""
    path = Path(path)
    return from_table(_read_table(path), path)


class DemoWriter:
    """Records finished episodes to one demonstrations file.

    ``add(episode)`` appends a :class:`DemoEpisode`; the file is rewritten whole and
    atomically when ``flush()`` is called, at most every ``flush_seconds`` by ``add``
    (0: after every episode) and when the writer closes (also on Ctrl-C: ``with DemoWriter(...)``
    flushes what it holds on the way out). An existing file is appended to (its episodes are
    checked and kept, new ones numbered after them) unless ``overwrite``. A second writer of
    the same file, in this process or another, is refused while the first is open.
    """

    def __init__(
        self, path: str | os.PathLike[str], flush_seconds: float = 0.0, overwrite: bool = False
    ) -> None:
        self.path = Path(path)
        if not math.isfinite(flush_seconds) or flush_seconds < 0:
            raise ValueError(f"flush_seconds must be a finite number >= 0, got {flush_seconds}")
        self.flush_seconds = float(flush_seconds)
        if self.path.exists() and self.path.is_dir():
            raise _fail(self.path, "is a folder; give a file name such as demos.parquet")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        lock = try_lock(self.path.with_name(f".{self.path.name}.lock"))
        if lock is None:
            raise _fail(
                self.path, "is being written by another recording session (refused: two "
                "sessions must not write one file)"
            )
        self._lock = lock
        self._tables: list[pa.Table] = []
        self.existing = 0
        self.existing_settings: tuple[EpisodeSettings, ...] = ()
        """The settings of the episodes already in the file (appended to), in order."""
        if self.path.exists() and not overwrite:
            try:
                old = load_demos(self.path)
            except DemosError:
                self._release()
                raise
            self._tables.append(old.table)
            self.existing = old.n_episodes
            self.existing_settings = old.settings
        self.n_episodes = self.existing
        self.written = self.existing
        self._last = time.monotonic()
        self._closed = False

    def add(self, episode: DemoEpisode) -> int:
        """Append one finished episode; returns its index in the file."""
        if self._closed:
            raise ValueError(f"{self.path}: the writer is closed")
        if not (episode.terminated[-1] or episode.truncated[-1]):
            raise ValueError("only finished episodes are recorded (the last step must end it)")
        index = self.n_episodes
        self._tables.append(episode.table(index))
        self.n_episodes += 1
        if time.monotonic() - self._last >= self.flush_seconds:
            self.flush()
        return index

    def add_table(self, table: pa.Table) -> int:
        """Append finished episodes as a table of :data:`SCHEMA` numbered from 0 (as
        :func:`decisions_table` makes them); returns the index of the first."""
        if self._closed:
            raise ValueError(f"{self.path}: the writer is closed")
        if table.num_rows == 0:
            return self.n_episodes
        episode = table.column("episode").to_numpy()
        count = int(episode[-1]) + 1
        index = self.n_episodes
        renumbered = pa.array(episode + index, pa.int64())
        self._tables.append(table.set_column(0, SCHEMA.field("episode"), renumbered))
        self.n_episodes += count
        if time.monotonic() - self._last >= self.flush_seconds:
            self.flush()
        return index

    def flush(self) -> None:
        """Write every episode held so far to the file (atomically)."""
        if self.n_episodes == self.written and (self.path.exists() or self.n_episodes == 0):
            return
        table = _concat(self._tables)
        self._tables = [table]
        write_table(self.path, table)
        self.written = self.n_episodes
        self._last = time.monotonic()

    def _release(self) -> None:
        self._lock.close()  # closing the file releases its lock

    def close(self) -> None:
        """Flush and release the file."""
        if self._closed:
            return
        try:
            self.flush()
        finally:
            self._closed = True
            self._release()

    def __enter__(self) -> DemoWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
