"""A diagonal predator, made in a temporary copy of the package: the files it touches.

The predator's action set is its own (``N_PREDATOR_ACTIONS``, ``PREDATOR_DR``/``PREDATOR_DC``
in domain/rules.py), and every array of a predator choice is sized by that name. So an option
that lets the predator also move diagonally (a rule of :class:`WorldRules`, a code in
:class:`Params`) is an edit of the rules core, of the params the world config builds, and of
the exact model, which enumerates the predator's moves: :data:`TOUCHED`. The test makes that
edit in a copy, then plays it through the rules, the exact model, the compiled engine and the
module trainer (which steps by the world's params: :meth:`TrainConfig.params`), with no edit
of their own, and checks the standard predator is unchanged there.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import modarb

TOUCHED = ("domain/config.py", "domain/rules.py", "exact/mdp.py")
"""The package's files the option edits (docs/domain.md lists them too)."""

PATCH = {
    "domain/rules.py": [
        (
            "PREDATOR_ACTION_NAMES = ACTION_NAMES\n"
            "PREDATOR_DR = ACTION_DR.copy()\n"
            "PREDATOR_DC = ACTION_DC.copy()\n",
            'PREDATOR_ACTION_NAMES = ACTION_NAMES + ("Up-left", "Up-right", "Down-left", '
            '"Down-right")\n'
            "PREDATOR_DR = np.array([-1, 1, 0, 0, -1, -1, 1, 1], dtype=np.int64)\n"
            "PREDATOR_DC = np.array([0, 0, -1, 1, -1, 1, -1, 1], dtype=np.int64)\n"
            'PREDATORS = ("four", "diagonal")\n'
            "PREDATOR_MOVES = (4, 8)\n",
        ),
        (
            "    def __post_init__(self) -> None:\n"
            '        for name, allowed in (("capture", CAPTURES), ("map_draw", MAP_DRAWS)):',
            '    predator: str = "four"\n'
            "\n"
            "    def __post_init__(self) -> None:\n"
            '        for name, allowed in (("capture", CAPTURES), ("map_draw", MAP_DRAWS),\n'
            '                              ("predator", PREDATORS)):',
        ),
        (
            "    @property\n    def map_code(self) -> int:",
            "    @property\n    def predator_code(self) -> int:\n"
            "        return PREDATOR_MOVES[PREDATORS.index(self.predator)]\n\n"
            "    @property\n    def map_code(self) -> int:",
        ),
        (
            '    """Whether a capture step still pays the agent\'s cell."""\n',
            '    """Whether a capture step still pays the agent\'s cell."""\n'
            "    predator_moves: int = 4\n",
        ),
        (
            "        base.score_capture,\n    )",
            "        base.score_capture,\n        base.predator_moves,\n    )",
        ),
        (
            "    pr: int, pc: int, ar: int, ac: int, m: int, p_chase: float, rng: np.ndarray, "
            "scratch: np.ndarray\n) -> int:",
            "    pr, pc, ar, ac, m, p_chase, rng, scratch, n=4\n) -> int:",
        ),
        (
            "        chase_scores(pr, pc, ar, ac, m, scratch)\n"
            "        return argmax_random_tie(scratch, rng)\n"
            "    return randint(rng, N_PREDATOR_ACTIONS)",
            "        chase_scores(pr, pc, ar, ac, m, scratch, n)\n"
            "        return argmax_random_tie(scratch[:n], rng)\n"
            "    return randint(rng, n)",
        ),
        (
            "def chase_scores(pr: int, pc: int, ar: int, ac: int, m: int, scores: np.ndarray) "
            "-> None:",
            "def chase_scores(pr, pc, ar, ac, m, scores, n=4) -> None:",
        ),
        (
            "    for a in range(N_PREDATOR_ACTIONS):\n        nr, nc = predator_move(",
            "    for a in range(n):\n        nr, nc = predator_move(",
        ),
        (
            "    pr: int, pc: int, ar: int, ac: int, m: int, p_chase: float, probs: np.ndarray\n"
            ") -> None:",
            "    pr, pc, ar, ac, m, p_chase, probs, n=4\n) -> None:",
        ),
        (
            "    chase_scores(pr, pc, ar, ac, m, probs)\n"
            "    best = probs[0]\n"
            "    for a in range(1, N_PREDATOR_ACTIONS):",
            "    for a in range(N_PREDATOR_ACTIONS):\n"
            "        probs[a] = -np.inf\n"
            "    chase_scores(pr, pc, ar, ac, m, probs, n)\n"
            "    best = probs[0]\n"
            "    for a in range(1, N_PREDATOR_ACTIONS):",
        ),
        (
            "    rand = (1.0 - p_chase) / N_PREDATOR_ACTIONS\n"
            "    for a in range(N_PREDATOR_ACTIONS):\n"
            "        probs[a] = rand + (p_chase / k if probs[a] == best else 0.0)",
            "    rand = (1.0 - p_chase) / n\n"
            "    for a in range(N_PREDATOR_ACTIONS):\n"
            "        probs[a] = (rand if a < n else 0.0) + (p_chase / k if probs[a] == best "
            "else 0.0)",
        ),
        (
            "params.p_chase, rng, scratch\n    )",
            "params.p_chase, rng, scratch,\n        params.predator_moves,\n    )",
        ),
        (
            "    oa = predator_action(orow, ocol, ar, ac, m, params.p_chase, rng, scratch)",
            "    oa = predator_action(orow, ocol, ar, ac, m, params.p_chase, rng, scratch,\n"
            "                         params.predator_moves)",
        ),
    ],
    "domain/config.py": [
        (
            "            self.rules.score_capture_step,\n        )",
            "            self.rules.score_capture_step,\n            self.rules.predator_code,\n"
            "        )",
        ),
    ],
    "exact/mdp.py": [
        (
            "def _positions(m: int, p_chase: float, prob: np.ndarray) -> None:",
            "def _positions(m: int, p_chase: float, prob: np.ndarray, n: int) -> None:",
        ),
        (
            "m, p_chase, probs\n            )",
            "m, p_chase, probs, n\n            )",
        ),
        (
            "    _positions(m, p_chase, prob)\n    params = world.params(p_chase, "
            "limit=_NO_TRUNCATION)\n",
            "    params = world.params(p_chase, limit=_NO_TRUNCATION)\n"
            "    _positions(m, p_chase, prob, params.predator_moves)\n",
        ),
    ],
}

CHECK = """
import numpy as np
from modarb.domain.config import WorldConfig
from modarb.domain.layout import parse_layout
from modarb.domain.rules import N_PREDATOR_ACTIONS, PR, PC, WorldRules, step
from modarb.engine import record_trial
from modarb.exact.mdp import build_model
from modarb.modules.artifact import ModuleSet
from modarb.modules.classes import THESIS_CLASSES
from modarb.modules.config import TrainConfig
from modarb.modules.training import train_class

assert N_PREDATOR_ACTIONS == 8
diag = WorldRules(predator="diagonal")
out = {}
for name, rules in (("four", WorldRules()), ("diagonal", diag)):
    world = WorldConfig(size=5, p_chase=1.0, rules=rules)
    # The rules: a chasing predator at (0, 0), the agent at the centre of a 5 x 5 map.
    state = np.array([2, 2, 0, 0, 1, 0], dtype=np.int64)
    prize = np.zeros((5, 5), np.uint8)
    prize[4, 4] = 1
    obstacle = np.zeros((5, 5), np.uint8)
    rng = np.array([12345], dtype=np.uint64)
    step(state, prize, obstacle, 0, world.params(), rng, np.zeros(3), np.zeros(8))
    rules_after = (int(state[PR]), int(state[PC]))
    # The exact model: every predator distribution sums to 1 and, half of the moves random,
    # gives each of the predator's actions a positive probability.
    model = build_model(parse_layout("X..\\n.A.\\n..*"), 0.5, world=WorldConfig(size=3,
                        rules=rules))
    assert np.allclose(model.predator.sum(axis=1), 1.0)
    # The compiled engine (Q tables of zeros: the agent's ties drawn), first step.
    q = {c.name: np.zeros((81, 4)) for c in THESIS_CLASSES}
    ms = ModuleSet(THESIS_CLASSES, q, TrainConfig(size=5))
    rec = record_trial(ms, "combination", 7, p_obstacle=0.0, world=world)
    # Module training: the predator class trains against the world's predator.
    trained = train_class(THESIS_CLASSES[2], TrainConfig(size=3, episodes=2, rules=rules))
    out[name] = (rules_after, (int(rec[0, 3]), int(rec[0, 4])),
                 int((model.predator > 0).sum(axis=1).max()), trained)
assert not np.array_equal(out["four"][3], out["diagonal"][3])
out = {k: v[:3] for k, v in out.items()}
print(out)
assert out["diagonal"][0] == (1, 1), out
assert out["diagonal"][1] == (1, 1), out
assert out["four"][0] in ((1, 0), (0, 1)) and out["four"][1] in ((1, 0), (0, 1)), out
assert out["four"][2] == 4 and out["diagonal"][2] == 8, out
print("ok")
"""


def _patched_copy(dst: Path) -> list[str]:
    """Copy the package to ``dst`` with :data:`PATCH` applied; returns the files that differ
    from the original, relative to the package."""
    src = Path(modarb.__file__).resolve().parent
    shutil.copytree(src, dst / "modarb", ignore=shutil.ignore_patterns("__pycache__"))
    for rel, edits in PATCH.items():
        path = dst / "modarb" / rel
        text = path.read_text()
        for old, new in edits:
            assert text.count(old) == 1, f"{rel}: the diagonal option's anchor moved: {old!r}"
            text = text.replace(old, new)
        path.write_text(text)
    return sorted(
        p.relative_to(dst / "modarb").as_posix()
        for p in (dst / "modarb").rglob("*.py")
        if p.read_bytes() != (src / p.relative_to(dst / "modarb")).read_bytes()
    )


@pytest.mark.slow
def test_a_diagonal_predator_touches_the_rules_core_its_params_and_the_exact_model(tmp_path):
    touched = _patched_copy(tmp_path / "src")
    assert tuple(touched) == TOUCHED
    env = dict(os.environ, PYTHONPATH=str(tmp_path / "src"), NUMBA_CACHE_DIR=str(tmp_path / "c"))
    run = subprocess.run(
        [sys.executable, "-c", CHECK], env=env, capture_output=True, text=True, cwd=tmp_path
    )
    assert run.returncode == 0, run.stdout + run.stderr[-3000:]
    assert run.stdout.strip().endswith("ok")
