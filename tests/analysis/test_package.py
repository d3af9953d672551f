"""modarb.analysis exports its main functions lazily."""

import subprocess
import sys

import modarb.analysis as analysis


def test_exports_resolve():
    for name in analysis.__all__:
        assert getattr(analysis, name) is not None, name
    assert analysis.summarize.__module__ == "modarb.analysis.summary"


def test_import_is_cheap():
    code = (
        "import sys, modarb.analysis; "
        "print(any(m.startswith(('matplotlib', 'scipy.stats')) for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_cli_and_package_import_neither_matplotlib_nor_scipy_stats():
    # `modarb --help` and `import modarb` load them only when a command draws or tests.
    code = (
        "import sys, modarb, modarb.cli; "
        "print(sorted({m.split('.')[0] + ('.stats' if m.startswith('scipy.stats') else '') "
        "for m in sys.modules if m.startswith(('matplotlib', 'scipy.stats'))}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
