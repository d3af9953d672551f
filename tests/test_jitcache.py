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
