"""numba's cache is keyed by the compiled code, so an edit can never meet a stale caller."""

import os
import subprocess
import sys

import numba.core.config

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
