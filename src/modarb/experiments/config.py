"""The settings of a sweep (thesis Chapter 3 section 3, Chapter 4 section 5), checked once.

A sweep runs every arbitrator on every (p_obstacle, p_chase) setting of two grids, on
``maps`` random maps per setting. The defaults are the thesis's protocol: a 9 x 9 world,
p_prize 0.2, 1000 steps, p_obstacle 0, 0.05, ..., 0.5 and p_chase 0.5, 0.55, ..., 1.0
(11 x 11 = 121 settings), 300 maps per setting, the three arbitrators of Chapter 4.

A grid is written ``START:STOP:STEP`` (STOP included) or as a comma list; :func:`parse_grid`
reads both. A config can come from a TOML file of the same field names
(:meth:`SweepConfig.from_toml`) and goes back to one (:func:`to_toml`). The world every trial
plays in is one value, ``world`` (a :class:`~modarb.domain.config.WorldConfig`), written as a
``[world]`` table; files of the earlier flat form (``size = 9`` at the top level) still load.
"""

from __future__ import annotations

import itertools
import math
import os
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from functools import cache
from pathlib import Path
from typing import Any

from modarb._fielddocs import field_docs as _field_docs
from modarb.arbitration import THESIS_ARBITRATORS, get_arbitrator, load_plugins, plugin_loaded
from modarb.domain.config import THESIS_P_CHASE, THESIS_P_OBSTACLE, WorldConfig, check_int
from modarb.domain.rng import MAX_SEED
from modarb.domain.rules import RULE_SETS

BACKENDS = ("local", "ray")
"""Where chunks run: ``local`` processes on this machine, or a ``ray`` cluster."""
MAX_GRID_VALUES = 10_000
"""Most values one grid may have (a guard against a mistyped STEP)."""
MAX_TRIALS = 10_000_000
"""Most trials of one sweep (arbitrators x settings x maps; the thesis's is 108,900). Its seeds
and its final table are held in memory (about 100 bytes a trial), so a larger sweep is
refused before anything is allocated; split it into several sweeps instead."""
GRID_DECIMALS = 10
"""Values of a START:STOP:STEP grid are rounded to this many decimals (0.15, not
0.15000000000000002), so the same text always gives the same floats."""
IDENTITY_FIELDS = (
    "rules",
    "arbitrators",
    "maps",
    "p_obstacle",
    "p_chase",
    "p_prize",
    "max_steps",
    "size",
    "seed",
    "chunk_trials",
)
"""Settings that fix a run's results and file layout, under the flat names a run's identity
has always used (``rules``, ``p_prize``, ``max_steps`` and ``size`` are the world's); a run
folder resumes only under the same values. The others (workers, backend, address) say where
it runs and may change. The world's rewards join the identity only when they differ from the
thesis's, so that every run made before they could be set keeps its identity."""
WORLD_FIELDS = ("size", "p_prize", "max_steps", "rules", "r_prize", "r_obstacle", "r_predator")
"""The :class:`~modarb.domain.config.WorldConfig` fields a sweep's ``world`` table holds; its
``p_obstacle`` and ``p_chase`` are the sweep's grids, one value per trial."""
REWARD_FIELDS = ("r_prize", "r_obstacle", "r_predator")


def _grid_error(field: str, text: str, reason: str) -> ValueError:
    return ValueError(
        f"{field}: {reason} (got {text!r}; write START:STOP:STEP with STOP "
        f"included, or a comma list, of probabilities in [0, 1])"
    )


def _number(part: str, field: str, text: str, what: str) -> float:
    try:
        v = float(part)
    except ValueError:
        raise _grid_error(field, text, f"{what} {part.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise _grid_error(field, text, f"{what} {part.strip()!r} is not finite")
    return v


def _check_values(values: Sequence[float], field: str, text: str) -> tuple[float, ...]:
    if not values:
        raise _grid_error(field, text, "the grid is empty")
    if len(values) > MAX_GRID_VALUES:
        raise _grid_error(field, text, f"{len(values)} values, more than {MAX_GRID_VALUES}")
    for v in values:
        if not 0.0 <= v <= 1.0:
            raise _grid_error(field, text, f"value {v!r} is outside [0, 1]")
    for a, b in itertools.pairwise(values):
        if not b > a:
            raise _grid_error(
                field, text, f"values must be strictly increasing, {a!r} is followed by {b!r}"
            )
    return tuple(float(v) for v in values)


def grid_text(values: Sequence[float]) -> str:
    """A grid as :func:`parse_grid` reads it: ``START:STOP:STEP`` for three or more evenly
    spaced values, else a comma list.

    >>> grid_text(parse_grid("0:0.5:0.05", "p_obstacle"))
    '0:0.5:0.05'
    >>> grid_text((0.2, 0.5))
    '0.2,0.5'
    """
    vals = [float(v) for v in values]
    if len(vals) >= 3:
        step = round(vals[1] - vals[0], 12)
        if step > 0 and all(abs(b - a - step) < 1e-9 for a, b in itertools.pairwise(vals)):
            return f"{vals[0]:g}:{vals[-1]:g}:{step:g}"
    return ",".join(f"{v:g}" for v in vals)


def parse_grid(text: str, field: str) -> tuple[float, ...]:
    """The values of a grid written ``START:STOP:STEP`` or ``V1,V2,...``.

    A range holds ``START + k * STEP`` for ``k = 0 .. K`` where ``K = (STOP - START) / STEP``
    must be a whole number (STOP is included; a STOP that whole STEPs miss is an error, not
    silently dropped), each value rounded to :data:`GRID_DECIMALS` decimals. A list is taken
    as written. Every value must be a probability in [0, 1], the values strictly increasing.
    ``field`` names the option in the ``ValueError`` raised for anything else.

    >>> parse_grid("0:0.5:0.05", "p_obstacle")[:4]
    (0.0, 0.05, 0.1, 0.15)
    >>> len(parse_grid("0.5:1.0:0.05", "p_chase"))
    11
    >>> parse_grid("0.2, 0.5", "p_obstacle")
    (0.2, 0.5)
    """
    if not isinstance(text, str):
        raise ValueError(f"{field}: expected text such as '0:0.5:0.05' or '0.1,0.2', got {text!r}")
    body = text.strip()
    if not body:
        raise _grid_error(field, text, "the grid is empty")
    if ":" in body:
        parts = body.split(":")
        if len(parts) != 3:
            raise _grid_error(field, text, "a range has exactly three parts START:STOP:STEP")
        start, stop, step = (
            _number(p, field, text, w)
            for p, w in zip(parts, ("START", "STOP", "STEP"), strict=True)
        )
        if step <= 0.0:
            raise _grid_error(field, text, f"STEP must be > 0, got {step!r}")
        if start > stop:
            raise _grid_error(field, text, f"START {start!r} > STOP {stop!r}: the range is empty")
        span = (stop - start) / step
        if span > MAX_GRID_VALUES:
            raise _grid_error(field, text, f"more than {MAX_GRID_VALUES} values")
        count = round(span)
        if abs(span - count) > 1e-9 * max(1.0, span):
            raise _grid_error(
                field, text, f"STOP {stop!r} is not START plus a whole number of STEPs {step!r}"
            )
        values = [round(start + k * step, GRID_DECIMALS) for k in range(count + 1)]
        values[-1] = round(stop, GRID_DECIMALS)
        return _check_values(values, field, text)
    values = [_number(p, field, text, "value") for p in body.split(",")]
    return _check_values(values, field, text)


def _grid_field(value: Any, field: str) -> tuple[float, ...]:
    if isinstance(value, str):
        return parse_grid(value, field)
    if isinstance(value, int | float) and not isinstance(value, bool):
        value = [value]
    try:
        items = list(value)
    except TypeError:
        raise ValueError(
            f"{field} must be a grid text such as '0:0.5:0.05' or a sequence of "
            f"numbers in [0, 1], got {value!r}"
        ) from None
    out = []
    for v in items:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ValueError(f"{field} must hold numbers in [0, 1], got {v!r}")
        out.append(float(v))
    return _check_values(out, field, repr(value))


def _plugin_specs(value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [s.strip() for s in value.split(",") if s.strip()]
    try:
        specs = tuple(value)
    except TypeError:
        raise ValueError(
            f"plugins must be a comma list or a sequence of module names or .py files, "
            f"got {value!r}"
        ) from None
    return specs


def _absolute_files(specs: tuple[str, ...]) -> tuple[str, ...]:
    """``specs`` with each ``.py`` file as its absolute path (module names as they are), so
    that a config written from them means the same files from any folder."""
    return tuple(str(Path(s.strip()).resolve()) if s.strip().endswith(".py") else s for s in specs)


def _files_beside(specs: tuple[str, ...], folder: Path) -> tuple[str, ...]:
    """A config file's plugins, each relative ``.py`` path read from the file's ``folder``;
    one that is not there but is in the current folder (as files written before run configs
    recorded absolute paths meant it) from there. Absolute paths and module names as they
    are; a file found in neither place is a ``ValueError`` naming both."""
    out = []
    for s in specs:
        path = Path(s.strip()) if isinstance(s, str) else None
        if path is None or not s.strip().endswith(".py") or path.is_absolute():
            out.append(s)
            continue
        beside = folder / path
        if not beside.is_file() and not path.is_file():
            raise ValueError(
                f"plugins: no file {s!r} beside the config file (in {str(folder)!r}) or in the "
                f"current folder; name the plugin with --plugin PATH (in Python, plugins=)"
            )
        out.append(str((beside if beside.is_file() else path).resolve()))
    return tuple(out)


def load_sweep_plugins(value: Any, log: Callable[[str], None] | None = None) -> tuple[str, ...]:
    """Import the plugins ``value`` names (a comma list or a sequence, as
    :attr:`SweepConfig.plugins`), ``log`` receiving a line naming each first; returns them
    as a tuple, each ``.py`` file as its absolute path, or ``ValueError`` starting
    ``plugins:``."""
    specs = _plugin_specs(value)
    try:
        load_plugins(specs, log)
    except ValueError as exc:
        raise ValueError(f"plugins: {str(exc).removeprefix('plugin: ')}") from None
    return _absolute_files(specs)


def _file_plugins(
    data: Mapping[str, Any], import_plugins: bool, log: Callable[[str], None] | None
) -> None:
    """A config file's ``plugins``: imported (each named to ``log`` first) only when
    ``import_plugins``; otherwise any not imported already is a ``ValueError`` saying how
    to run it. A config file is data: one edited by someone else must not run their code."""
    if "plugins" not in data:
        return
    specs = _plugin_specs(data["plugins"])
    if import_plugins:
        load_sweep_plugins(specs, log)
        return
    try:
        pending = [s for s in specs if not plugin_loaded(s)]
    except ValueError as exc:
        raise ValueError(f"plugins: {str(exc).removeprefix('plugin: ')}") from None
    if pending:
        listed = ",".join(pending)
        raise ValueError(
            f"plugins lists {listed!r}, code that reading a config does not import; to run "
            f"it, name it yourself with --plugin {listed} (or pass --import-config-plugins; "
            f"in Python, import_plugins=True)"
        )


def _arbitrators_field(value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [s.strip() for s in value.split(",")]
    try:
        names = tuple(value)
    except TypeError:
        raise ValueError(
            f"arbitrators must be a comma list or a sequence of names, got {value!r}"
        ) from None
    if not names:
        raise ValueError("arbitrators must name at least one arbitrator")
    for n in names:
        try:
            get_arbitrator(n)
        except ValueError as exc:
            raise ValueError(
                f"arbitrators: {exc} (an arbitrator of your own: name its plugin in plugins, "
                "--plugin; docs/arbitrators.md)"
            ) from None
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"arbitrators: each name may appear once, {dup} repeat")
    return names


def world_table(world: WorldConfig, names: Sequence[str] = WORLD_FIELDS) -> dict[str, Any]:
    """The fields ``names`` of ``world`` as plain TOML/JSON values (rules by their set's name,
    or a table of their fields when they are no named set)."""
    d = world.to_dict()
    return {name: d[name] for name in names}


def split_world(
    data: Mapping[str, Any], names: Sequence[str] = WORLD_FIELDS
) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(others, world)``: a config mapping's own fields, and its world fields, read from a
    ``world`` table or from the earlier flat form (``size = 9`` beside the config's own
    fields), which still loads. A world field given both ways, a ``world`` that is not a
    table, or a name of the table outside ``names`` is a ``ValueError`` naming it."""
    others = dict(data)
    table = others.pop("world", {})
    if isinstance(table, WorldConfig):
        table = world_table(table, names)
    if not isinstance(table, Mapping):
        raise ValueError(f"world must be a table of {', '.join(names)}, got {table!r}")
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ValueError(
            f"unknown field(s) world.{', world.'.join(unknown)}; "
            f"allowed in world: {', '.join(names)}"
        )
    world = dict(table)
    for name in names:
        if name in others:
            if name in world:
                raise ValueError(f"{name} is given twice, at the top level and in world; keep one")
            world[name] = others.pop(name)
    return others, world


def _sweep_world(
    world: object, p_obstacle: Sequence[float], p_chase: Sequence[float]
) -> WorldConfig:
    """The sweep's world: ``world``'s fields with the grids' largest p_obstacle and p_chase,
    so that the world's own checks see the worst case (each trial gets its own values)."""
    if isinstance(world, WorldConfig):
        given = world_table(world)
    elif isinstance(world, Mapping):
        _, given = split_world({"world": world})
    else:
        raise ValueError(f"world must be a WorldConfig or a table of its fields, got {world!r}")
    return WorldConfig(**given, p_obstacle=max(p_obstacle), p_chase=max(p_chase))


@dataclass(frozen=True)
class SweepConfig:
    """One sweep: which arbitrators, which settings, how many maps, where it runs.

    Constructing one checks every field and raises ``ValueError`` naming the field and what
    is allowed. Grids and arbitrators may be given as text (``"0:0.5:0.05"``,
    ``"combination,voting"``) or sequences; they are stored as tuples.
    """

    arbitrators: tuple[str, ...] = tuple(THESIS_ARBITRATORS)
    """Arbitrators to compare, in the order of the results (thesis Chapter 4: combination,
    selection, voting)."""
    maps: int = 300
    """Random maps per (p_obstacle, p_chase) setting; each arbitrator plays each once
    (thesis: 300). A sweep holds at most 10,000,000 trials."""
    p_obstacle: tuple[float, ...] = THESIS_P_OBSTACLE
    """Grid of obstacle probabilities per free cell (thesis: 0:0.5:0.05, 11 values)."""
    p_chase: tuple[float, ...] = THESIS_P_CHASE
    """Grid of probabilities that the predator chases (thesis: 0.5:1.0:0.05, 11 values)."""
    world: WorldConfig = field(default_factory=WorldConfig)
    """The world every trial plays in (size, p_prize, max_steps, rewards, rules; thesis:
    the defaults). Its p_obstacle and p_chase are set to the grids' largest; each trial gets
    its own. Its rules must be a named set: the name also picks the agent's rules."""
    seed: int = 0
    """Root seed in [0, 2**63); the trial seed of a (setting, map) derives from it."""
    workers: int | None = None
    """Local backend: worker processes (default 1, in this process; the engine already uses
    every core), at most one a usable core and one a chunk to run (the sweep says when it
    starts fewer). Ray backend: most chunks in flight at once (default: all)."""
    backend: str = "local"
    """Where chunks run: 'local' (this machine) or 'ray' (a Ray cluster)."""
    address: str | None = None
    """Ray only: cluster address ('auto', 'ray://HOST:10001', 'HOST:6379'); default: a
    running local cluster if there is one, else a new local instance."""
    chunk_trials: int = 3300
    """Target trials per chunk: a chunk is one arbitrator on a block of whole settings
    (default 3300 = 11 settings x 300 maps, 33 chunks for the thesis sweep)."""
    plugins: tuple[str, ...] = ()
    """Plugins imported before the arbitrators are checked, comma-separated: module names
    ('mypkg.arbs') or .py files that register arbitrators (docs/arbitrators.md), kept as
    absolute paths. Those a config file lists are imported only on request: named again
    here, or import_plugins; a relative path there is read from the file's folder."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "plugins", load_sweep_plugins(self.plugins))
        set_(self, "arbitrators", _arbitrators_field(self.arbitrators))
        set_(self, "maps", check_int(self.maps, "maps", 1, MAX_TRIALS))
        set_(self, "p_obstacle", _grid_field(self.p_obstacle, "p_obstacle"))
        set_(self, "p_chase", _grid_field(self.p_chase, "p_chase"))
        world = _sweep_world(self.world, self.p_obstacle, self.p_chase)
        if world.rules.name not in RULE_SETS:
            raise ValueError(
                f"rules must be one of {', '.join(RULE_SETS)} in a sweep (the name also picks "
                f"the agent's rules); got custom rules {world.rules.to_dict()}"
            )
        set_(self, "world", world)
        if self.n_trials > MAX_TRIALS:
            raise ValueError(
                f"maps: {len(self.arbitrators)} arbitrators x {self.n_settings} settings x "
                f"{self.maps} maps = {self.n_trials:,} trials, more than {MAX_TRIALS:,} in one "
                f"sweep; use fewer maps or settings, or split the sweep"
            )
        world.require_random_maps()
        seed = check_int(self.seed, "seed", 0)
        if seed > MAX_SEED:
            raise ValueError(f"seed must be an integer in [0, 2**63), got {seed}")
        set_(self, "seed", seed)
        if self.workers is not None:
            set_(self, "workers", check_int(self.workers, "workers", 1))
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}; got {self.backend!r}")
        if self.address is not None:
            if not isinstance(self.address, str) or not self.address.strip():
                raise ValueError(f"address must be a non-empty text, got {self.address!r}")
            if self.backend != "ray":
                raise ValueError(
                    "address is only used with backend 'ray'; add --backend ray or drop --address"
                )
        set_(self, "chunk_trials", check_int(self.chunk_trials, "chunk_trials", 1))

    @property
    def rule_set(self) -> str:
        """The name of the world's rule set ('standard' or 'original'), which also names the
        agent's rules (:data:`~modarb.arbitration.rules.AGENT_RULES`)."""
        return self.world.rules.name

    @property
    def n_settings(self) -> int:
        """Number of (p_obstacle, p_chase) settings."""
        return len(self.p_obstacle) * len(self.p_chase)

    @property
    def n_trials(self) -> int:
        """Trials of the whole sweep: arbitrators x settings x maps."""
        return len(self.arbitrators) * self.n_settings * self.maps

    @property
    def settings_per_chunk(self) -> int:
        """Whole settings in one chunk: ``max(1, chunk_trials // maps)``."""
        return max(1, self.chunk_trials // self.maps)

    def to_dict(self) -> dict[str, Any]:
        """Every field as plain JSON/TOML values (tuples become lists, the world a table of
        :data:`WORLD_FIELDS`)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, WorldConfig):
                v = world_table(v)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    def flat(self) -> dict[str, Any]:
        """:meth:`to_dict` with the world's fields beside the others (the earlier form)."""
        d = self.to_dict()
        return {**d.pop("world"), **d}

    def identity(self) -> dict[str, Any]:
        """The :data:`IDENTITY_FIELDS` of :meth:`flat` (and any reward that is not the
        thesis's): what a resumed run must share."""
        d = self.flat()
        out = {k: d[k] for k in IDENTITY_FIELDS}
        thesis = WorldConfig()
        out.update({k: d[k] for k in REWARD_FIELDS if d[k] != getattr(thesis, k)})
        return out

    def updated(self, **changes: Any) -> SweepConfig:
        """This config with ``changes`` made, whose names may be its own fields or the
        world's (:data:`WORLD_FIELDS`): ``config.updated(size=7, maps=10)``."""
        world = world_table(self.world)
        for name in WORLD_FIELDS:
            if name in changes:
                world[name] = changes.pop(name)
        return SweepConfig._build({**self.to_dict(), "world": world, **changes})

    @classmethod
    def _build(cls, data: Mapping[str, Any]) -> SweepConfig:
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(allowed) - set(WORLD_FIELDS))
        if unknown:
            raise ValueError(
                f"unknown field(s) {', '.join(unknown)}; allowed: {', '.join(allowed)} "
                f"(and, in world or at the top level, {', '.join(WORLD_FIELDS)})"
            )
        others, world = split_world(data)
        return cls(**others, world=world)

    @classmethod
    def from_dict(
        cls,
        data: Mapping[str, Any],
        where: str = "config",
        import_plugins: bool = False,
        log: Callable[[str], None] | None = None,
        folder: str | os.PathLike[str] | None = None,
        plugins: Sequence[str] | None = None,
    ) -> SweepConfig:
        """A config from a mapping of field names, the world's in a ``world`` table or (the
        earlier, flat form) at the top level; unknown names are an error naming them.

        Its ``plugins`` are imported only with ``import_plugins`` (``log`` receives a line
        naming each before it is imported); otherwise one not imported already is a
        ``ValueError``: reading a config never runs code. With ``folder`` (the config
        file's), a relative ``.py`` path among them is read from there. ``plugins`` given
        (named by the user, imported already) replace the file's, which are then neither
        imported nor looked for."""
        if not isinstance(data, Mapping):
            raise ValueError(f"{where}: expected a table of sweep fields")
        try:
            if plugins is not None:
                data = {**data, "plugins": tuple(plugins)}
            elif folder is not None and "plugins" in data:
                plugins = _files_beside(_plugin_specs(data["plugins"]), Path(folder))
                data = {**data, "plugins": plugins}
            _file_plugins(data, import_plugins, log)
            return cls._build(data)
        except ValueError as exc:
            text = str(exc)
            raise ValueError(text if text.startswith(f"{where}:") else f"{where}: {text}") from None

    @classmethod
    def from_toml(
        cls,
        path: str | Path,
        import_plugins: bool = False,
        log: Callable[[str], None] | None = None,
        plugins: Sequence[str] | None = None,
    ) -> SweepConfig:
        """Read a TOML file whose top-level keys are field names (missing ones default), the
        world's in a ``[world]`` table or, as earlier files wrote them, at the top level.

        Grids may be text (``p_obstacle = "0:0.5:0.05"``) or arrays of numbers. The file's
        ``plugins`` are imported only with ``import_plugins``, a relative ``.py`` path read
        from the file's folder; ``plugins`` given replace them (:meth:`from_dict`).
        """
        p = Path(path)
        where = f"config file {str(p)!r}"
        try:
            data = tomllib.loads(p.read_text())
        except OSError as exc:
            raise ValueError(f"{where}: cannot read it ({exc.strerror})") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{where}: not valid TOML ({exc})") from None
        except RecursionError:
            raise ValueError(f"{where}: nested too deeply to be a sweep config") from None
        return cls.from_dict(data, where, import_plugins, log, folder=p.parent, plugins=plugins)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} to TOML")


def to_toml(config: SweepConfig) -> str:
    """The config as TOML that :meth:`SweepConfig.from_toml` reads back to an equal config
    (fields that are None are left out, so they take their defaults)."""
    lines = ["# modarb sweep config (resolved)"]
    d = config.to_dict()
    world = d.pop("world")
    for k, v in d.items():
        if v is not None:
            lines.append(f"{k} = {_toml_value(v)}")
    lines += ["", "[world]"] + [f"{k} = {_toml_value(v)}" for k, v in world.items()]
    return "\n".join(lines) + "\n"


@cache
def field_docs() -> dict[str, str]:
    """Each :class:`SweepConfig` field's docstring, as one line (the CLI's help texts), and
    each of :data:`WORLD_FIELDS` with :class:`~modarb.domain.config.WorldConfig`'s."""
    world = _field_docs(WorldConfig)
    return {**_field_docs(SweepConfig), **{k: world[k] for k in WORLD_FIELDS}}
