"""numba's cache is keyed by the compiled code, so an edit can never meet a stale caller."""

import gc
import os
import subprocess
import sys
import types

import numba.core.config
import pytest

from modarb import _jitcache


def test_cache_dir_names_the_code_fingerprint_and_setting_is_restored():
    path = _jitcache.cache_dir()
    assert _jitcache.code_fingerprint()[:16] in path.name
    # modarb's import gives numba's global setting back.
    assert numba.core.config.CACHE_DIR == os.environ.get("NUMBA_CACHE_DIR", "")


def test_fingerprint_changes_with_any_compiled_source(tmp_path):
    code = (
        "import modarb._jitcache as j, pathlib, sys;"
        "root = pathlib.Path(sys.argv[1]);"
        "print(j.code_fingerprint())"
    )
    before = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True
    ).stdout
    assert before.strip() == _jitcache.code_fingerprint()
    # A copy of the package with one rule file changed hashes differently.
    import shutil

    import modarb

    src = os.path.dirname(modarb.__file__)
    dst = tmp_path / "modarb"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
    rules = dst / "domain" / "rules.py"
    rules.write_text(rules.read_text() + "\n# edited\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    after = subprocess.run(
        [sys.executable, "-c", "import modarb._jitcache as j; print(j.code_fingerprint())"],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        cwd=tmp_path,
    ).stdout
    assert after.strip() != before.strip()


EXACT_PROBE = """
import numpy as np
from modarb.domain.layout import parse_layout
from modarb.exact.mdp import build_model
model = build_model(parse_layout("X..\\n.A*\\n..."), 1.0)
print(float(np.max(model.reward)))
"""


@pytest.mark.slow
def test_an_edited_rule_reaches_the_cached_exact_solver(tmp_path):
    """The exact solver inlines the rules; after an edit of rules.py in a copy of the
    package, the same cache folder must give the new reward, not the cached old one."""
    import shutil

    import modarb

    dst = tmp_path / "pkg" / "modarb"
    shutil.copytree(
        os.path.dirname(modarb.__file__), dst, ignore=shutil.ignore_patterns("__pycache__")
    )
    env = dict(
        os.environ, PYTHONPATH=str(tmp_path / "pkg"), NUMBA_CACHE_DIR=str(tmp_path / "cache")
    )

    def probe() -> float:
        out = subprocess.run(
            [sys.executable, "-c", EXACT_PROBE], capture_output=True, text=True, env=env
        )
        assert out.returncode == 0, out.stderr
        return float(out.stdout.strip().splitlines()[-1])

    assert probe() == 10.0  # collecting the prize
    rules = dst / "domain" / "rules.py"
    text = rules.read_text()
    assert "components[C_PRIZE] = params.r_prize\n" in text
    rules.write_text(
        text.replace(
            "components[C_PRIZE] = params.r_prize\n", "components[C_PRIZE] = 3.0 * params.r_prize\n"
        )
    )
    assert probe() == 30.0


def _compiled_in(module: str, body: str = "x + 1"):
    """A fresh numba function whose ``py_func`` belongs to ``module`` (not yet compiled)."""
    namespace: dict = {"__name__": module}
    exec(f"def f(x):\n    return {body}\n", namespace)
    return numba.njit(namespace["f"])


def test_the_collector_runs_less_while_numba_compiles_modarb_only():
    from numba.core import event

    class Seen(event.Listener):
        def __init__(self):
            self.at_start = []

        def on_start(self, ev):  # registered after modarb's: sees what it set
            self.at_start.append(gc.get_threshold())

        def on_end(self, ev):
            pass

    assert _jitcache.collect_less_while_compiling() is _jitcache.collect_less_while_compiling()
    seen = Seen()
    before = gc.get_threshold()
    event.register("numba:compile", seen)
    try:
        assert _compiled_in("modarb.probe")(1) == 2
        assert _compiled_in("someone.else")(1) == 2
    finally:
        event.unregister("numba:compile", seen)
    raised = tuple(max(a, b) for a, b in zip(before, _jitcache.COMPILE_GC_THRESHOLD, strict=True))
    assert seen.at_start == [raised, before]
    assert gc.get_threshold() == before  # given back once the compile ended
    with pytest.raises(numba.core.errors.TypingError):
        _compiled_in("modarb.probe", "x + 'a'")(1)
    assert gc.get_threshold() == before  # and when it fails


def test_nested_compiles_give_the_thresholds_back_once_the_outer_one_ends():
    listener = _jitcache.CollectLess()
    before = gc.get_threshold()

    class Ev:
        def __init__(self, module):
            self.data = {"dispatcher": types.SimpleNamespace(py_func=_compiled_in(module).py_func)}

    listener.on_start(Ev("modarb.outer"))
    listener.on_start(Ev("numba.np.inner"))  # a compile nested in modarb's
    listener.on_end(Ev("numba.np.inner"))
    assert gc.get_threshold() != before
    listener.on_end(Ev("modarb.outer"))
    assert gc.get_threshold() == before
    listener.on_start(Ev("other.module"))  # not modarb's: nothing changes, nothing to undo
    assert gc.get_threshold() == before
    listener.on_end(Ev("other.module"))
    assert gc.get_threshold() == before and listener.depth == 0
