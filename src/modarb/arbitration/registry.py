"""The registry of arbitrators: the built-in files, :class:`Arbitrator`, the engine ids and
:func:`register` for user arbitrators (re-exported by :mod:`modarb.arbitration`)."""

from __future__ import annotations

import hashlib
import marshal
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from modarb.arbitration import (
    combination,
    greatest_mass,
    negotiated_w,
    selection,
    top_q,
    voting,
    w_learning,
)
from modarb.arbitration.interface import ArbitratorFile, Decision, EngineCode
from modarb.domain.rules import ACTION_NAMES, N_ACTIONS

ENGINES: tuple[EngineCode, ...] = (combination, selection, voting, negotiated_w)
"""The files with engine code; their order gives the engine ids."""
ENGINE_IDS: dict[str, int] = {m.NAME: k for k, m in enumerate(ENGINES)}
"""Engine id of each file with engine code, by its name: its index in :data:`ENGINES`."""
COMBINATION = ENGINE_IDS[combination.NAME]
SELECTION = ENGINE_IDS[selection.NAME]
VOTING = ENGINE_IDS[voting.NAME]
NEGOTIATED_W = ENGINE_IDS[negotiated_w.NAME]
"""The engine ids the compiled dispatch names (numba reads them as constants)."""
PLUGIN = -1
"""Engine id of a user arbitrator: the engine runs its decision over gathered rows."""
WEIGHT_KINDS = ("std", "max_q", "learned_w")


@dataclass(frozen=True)
class Arbitrator:
    """A registered arbitrator: what :class:`~modarb.arbitration.agent.ModularAgent`, the
    engine, sweeps and the report need of it."""

    name: str
    summary: str
    """One line: what it does."""
    default_tau: float
    fixed_tau: bool
    """Whether only ``tau = default_tau`` is accepted (a greedy arbitrator)."""
    weight_kind: str
    """The per-state strength it reads as ``w``: one of :data:`WEIGHT_KINDS`."""
    choose: Callable[..., int]
    """:meth:`~modarb.arbitration.interface.ArbitratorFile.choose`: the decision over
    explicit rows, with its trace."""
    explain: Callable[..., tuple[str, str]]
    """:meth:`~modarb.arbitration.interface.ArbitratorFile.explain`."""
    kind: int
    """Engine id: the index in :data:`ENGINES` of the code that runs it, or :data:`PLUGIN`."""
    decide: Decision | None = None
    """A user arbitrator's decision (``None`` for the built-ins)."""
    module: str | None = None
    """The module that registered a user arbitrator (imported again by worker processes);
    ``None`` for the built-ins."""
    label: str | None = None
    """Name in figures and reports (default: :data:`NAMES` or the name)."""
    colour: str | None = None
    """Colour in figures, ``#rrggbb`` (default: the report's palette)."""
    single_decider: bool = False
    """Whether one instance takes control at every decision and ``choose`` marks it alone in
    its trace, as in Module Selection (it is
    :attr:`~modarb.arbitration.agent.Explanation.decider`)."""
    source: tuple[str, ...] = ()
    """A user arbitrator's source files: the module that registered it and, if elsewhere,
    the file of its decision (empty for the built-ins, and for code with no file)."""
    source_sha256: str | None = None
    """SHA-256 of those files' bytes as they were when it was registered (of the decision's
    compiled code when it has no file); part of a sweep's identity, so that a run never mixes
    two versions of a plugin. ``None`` for the built-ins (modarb's own code is covered by
    its version and code fingerprint)."""

    @classmethod
    def from_file(cls, m: ArbitratorFile) -> Arbitrator:
        """The arbitrator of a built-in file (optional members as in
        :class:`~modarb.arbitration.interface.ArbitratorFile`)."""
        engine = getattr(m, "ENGINE", m)
        return cls(
            name=m.NAME,
            summary=m.SUMMARY,
            default_tau=float(m.DEFAULT_TAU),
            fixed_tau=bool(getattr(m, "FIXED_TAU", False)),
            weight_kind=str(getattr(m, "WEIGHTS", "std")),
            choose=m.choose,
            explain=m.explain,
            kind=ENGINES.index(engine),
            single_decider=bool(
                getattr(m, "SINGLE_DECIDER", getattr(engine, "SINGLE_DECIDER", False))
            ),
        )

    @property
    def builtin(self) -> bool:
        return self.module is None

    @property
    def compiled(self) -> bool:
        """Whether the rollout engine can run it (built in, or a numba-compiled decision)."""
        from numba.extending import is_jitted

        return self.kind != PLUGIN or is_jitted(self.decide)

    def tau(self, tau: object = None) -> float:
        """The temperature to use: ``tau`` checked, or the default when ``None``."""
        if tau is None:
            return self.default_tau
        t = check_tau(tau)
        if self.fixed_tau and t != self.default_tau:
            raise ValueError(
                f"tau of arbitrator {self.name!r} is fixed at {self.default_tau:g} "
                f"(it is greedy), got {t:g}"
            )
        return t

    def weights(self, modules, name: str) -> np.ndarray:
        """The per-state strengths ``w`` this arbitrator reads for module class ``name``."""
        kind = self.weight_kind
        if kind == "max_q":
            return np.ascontiguousarray(modules.tables[name].max(axis=1))
        if kind == "learned_w":
            if name not in modules.learned_w:
                raise ValueError(
                    f"arbitrator {self.name!r} needs learned W values, and these modules have "
                    f"none for class {name!r}: run 'modarb wlearn' on the modules file first"
                )
            return modules.learned_w[name]
        return modules.weights[name]

    def ready(self, modules) -> bool:
        """Whether ``modules`` carry what this arbitrator needs (learned W, if it uses W)."""
        if self.weight_kind != "learned_w":
            return True
        return all(n in modules.learned_w for n in modules.names)


ALL: tuple[ArbitratorFile, ...] = (
    combination,
    selection,
    voting,
    greatest_mass,
    top_q,
    negotiated_w,
    w_learning,
)
ARBITRATORS: dict[str, Arbitrator] = {m.NAME: Arbitrator.from_file(m) for m in ALL}
"""Every registered arbitrator by name: the built-ins, then those of :func:`register`."""
THESIS_ARBITRATORS = ("combination", "selection", "voting")
LITERATURE_ARBITRATORS = ("greatest-mass", "top-q", "negotiated-w", "w-learning")
NAMES = {
    "combination": "Module Combination",
    "voting": "Module Voting",
    "selection": "Module Selection",
    "greatest-mass": "Greatest Mass",
    "top-q": "Top Q",
    "negotiated-w": "Negotiated W",
    "w-learning": "W-learning",
}
"""The built-ins' names in figures and reports."""


def get_arbitrator(name: str) -> Arbitrator:
    """The arbitrator called ``name``, or ``ValueError`` listing the known names."""
    try:
        return ARBITRATORS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"arbitrator must be one of {', '.join(ARBITRATORS)}; got {name!r}"
        ) from None


_NAME = re.compile(r"[a-z0-9][a-z0-9_-]*")
_COLOUR = re.compile(r"#[0-9a-fA-F]{6}")


def _user_choose(name: str, decide: Decision) -> Callable[..., int]:
    """``choose`` of a user decision: the trace marks no instance and holds its scores."""

    def choose(q, w, n, tau, rng, trace, ap, order) -> int:
        scores = np.zeros(N_ACTIONS)
        action = check_action(decide(q, w, n, tau, rng, scores), name)
        trace[:n] = -1.0
        trace[n:] = scores
        return action

    return choose


def _user_explain(summary: str) -> Callable[..., tuple[str, str]]:
    def explain(advice, w, trace, action, mode) -> tuple[str, str]:
        return "scores", f"{summary}: {ACTION_NAMES[action]}"

    return explain


def check_action(action: object, name: str) -> int:
    """``action`` as an int in 0..3, or ``ValueError`` naming the arbitrator."""
    if isinstance(action, bool | np.bool_) or not isinstance(action, int | np.integer):
        raise ValueError(f"arbitrator {name!r} must return an action in 0..3, got {action!r}")
    if not 0 <= int(action) <= 3:
        raise ValueError(f"arbitrator {name!r} must return an action in 0..3, got {action!r}")
    return int(action)


def _origin(fn: object) -> tuple[str, int] | None:
    """Source file and line of a function (or of a numba dispatcher's Python function)."""
    code = getattr(getattr(fn, "py_func", fn), "__code__", None)
    return None if code is None else (code.co_filename, code.co_firstlineno)


def _source_digest(module: str, decide: object) -> tuple[tuple[str, ...], str]:
    """``(files, sha256)`` of a user arbitrator's code: the file of ``module`` and the file
    of ``decide`` (if another), hashed in that order, each file's bytes after their length;
    the decision's marshalled code object when neither has a readable file."""
    from pathlib import Path

    files: list[str] = []
    mod_file = getattr(sys.modules.get(module), "__file__", None)
    origin = _origin(decide)
    for f in (mod_file, origin[0] if origin else None):
        if f and Path(f).is_file() and str(Path(f).resolve()) not in files:
            files.append(str(Path(f).resolve()))
    h = hashlib.sha256()
    try:
        for f in files:
            data = Path(f).read_bytes()
            h.update(len(data).to_bytes(8, "little") + data)
    except OSError:
        files = []
    if not files:
        code = getattr(getattr(decide, "py_func", decide), "__code__", None)
        h = hashlib.sha256(marshal.dumps(code) if code is not None else repr(decide).encode())
    return tuple(files), h.hexdigest()


def register(
    name: str,
    decide: Decision,
    *,
    summary: str,
    default_tau: float = 0.0,
    fixed_tau: bool = False,
    weights: str = "std",
    explain: Callable[..., tuple[str, str]] | None = None,
    label: str | None = None,
    colour: str | None = None,
    module: str | None = None,
    single_decider: bool = False,
) -> Arbitrator:
    """Register a user arbitrator under ``name`` and return it (docs/arbitrators.md, "Write
    your own arbitrator").

    ``decide(q, w, n, tau, rng, scores) -> action`` is the decision over the ``n`` instances'
    Q rows and weights (:class:`~modarb.arbitration.interface.Decision`): any Python
    function for :class:`~modarb.arbitration.agent.ModularAgent`; the rollout engine
    (``run_trials``, ``record_trial``, sweeps) needs a numba ``@njit`` function. Every random
    draw must come from ``rng`` (the agent's stream of the trial seed): then a trial is a
    function of its seed, whatever the thread or worker count. ``weights`` selects what ``w``
    holds (:data:`WEIGHT_KINDS`); ``default_tau`` and ``fixed_tau`` the temperature passed
    as ``tau``. ``explain(advice, w, trace, action, mode) -> (label, reason)`` words a
    decision (``trace[n:]`` holds ``scores``); ``label`` and ``colour`` (``#rrggbb``) are
    its name and colour in figures. ``single_decider``: one instance decides alone and
    ``decide`` marks it in ``scores`` (see :attr:`Arbitrator.single_decider`). ``module`` is
    the module that registers it, imported by worker processes (default: the caller's).

    The arbitrator records its source files and their digest as read now
    (:attr:`Arbitrator.source_sha256`), which sweeps make part of a run's identity.

    Registering a name again from the same module, or with a decision from the same source
    line (one file imported under two names), replaces the entry; the built-ins' and other
    arbitrators' names are refused.
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(
            f"name must be lower-case letters, digits, '-' and '_' (starting with a letter or "
            f"digit), got {name!r}"
        )
    if module is None:
        module = str(sys._getframe(1).f_globals.get("__name__", "__main__"))
    old = ARBITRATORS.get(name)
    if old is not None and (
        old.builtin or (old.module != module and _origin(old.decide) != _origin(decide))
    ):
        where = "built in" if old.builtin else f"registered by module {old.module!r}"
        raise ValueError(f"name: arbitrator {name!r} is already {where}; choose another name")
    if not callable(decide):
        raise ValueError("decide must be a function (q, w, n, tau, rng, scores) -> action")
    if not isinstance(summary, str) or not summary.strip():
        raise ValueError("summary must be a non-empty text (one line: what it does)")
    if not isinstance(fixed_tau, bool):
        raise ValueError(f"fixed_tau must be True or False, got {fixed_tau!r}")
    if weights not in WEIGHT_KINDS:
        raise ValueError(f"weights must be one of {', '.join(WEIGHT_KINDS)}; got {weights!r}")
    if explain is not None and not callable(explain):
        raise ValueError("explain must be None or a function (advice, w, trace, action, mode)")
    if label is not None and (not isinstance(label, str) or not label.strip()):
        raise ValueError(f"label must be None or a non-empty text, got {label!r}")
    if colour is not None and (not isinstance(colour, str) or not _COLOUR.fullmatch(colour)):
        raise ValueError(f"colour must be None or '#rrggbb', got {colour!r}")
    summary = summary.strip()
    files, digest = _source_digest(module, decide)
    arb = Arbitrator(
        name=name,
        summary=summary,
        default_tau=check_tau(default_tau),
        fixed_tau=fixed_tau,
        weight_kind=weights,
        choose=_user_choose(name, decide),
        explain=explain or _user_explain(summary),
        kind=PLUGIN,
        decide=decide,
        module=module,
        label=label,
        colour=colour,
        single_decider=bool(single_decider),
        source=files,
        source_sha256=digest,
    )
    ARBITRATORS[name] = arb
    return arb


def unregister(name: str) -> None:
    """Remove the user arbitrator ``name`` (``ValueError`` for a built-in or unknown name)."""
    arb = get_arbitrator(name)
    if arb.builtin:
        raise ValueError(f"arbitrator {name!r} is built in and cannot be removed")
    del ARBITRATORS[name]

def display_name(name: str) -> str:
    """``name`` as figures and reports show it: a built-in's :data:`NAMES` entry, a user
    arbitrator's label, else the name."""
    arb = ARBITRATORS.get(name)
    if arb is not None and arb.label:
        return arb.label
    return NAMES.get(name, name)


def check_tau(tau: object) -> float:
    """Return ``tau`` as a float >= 0 (0 = greedy), or raise ``ValueError``."""
    if isinstance(tau, bool) or not isinstance(tau, int | float):
        raise ValueError(f"tau must be a number >= 0 (0 = greedy), got {tau!r}")
    t = float(tau)
    if not t >= 0.0 or t == float("inf"):
        raise ValueError(f"tau must be a finite number >= 0 (0 = greedy), got {t!r}")
    return t
