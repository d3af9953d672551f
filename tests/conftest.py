"""Shared fixtures: trained module sets, trained once per test session, and a headless
Chromium for the pages' browser tests; the check that a whole run (the fast loop or the full
one) imported every module of modarb."""

import os
import shutil
import sys
from pathlib import Path

import pytest

import modarb
from modarb.modules import train_modules


@pytest.fixture(scope="session")
def modules9():
    """The thesis's three classes trained at the defaults on the 9 x 9 world."""
    return train_modules()


@pytest.fixture(scope="session")
def modules5():
    """A small, quickly trained set on a 5 x 5 world."""
    return train_modules(size=5, episodes=5)


@pytest.fixture(scope="session")
def modules9_w(modules9):
    """modules9 with W-learning's W learned in the task (for the w-learning arbitrator)."""
    from modarb.engine.intask import InTaskConfig, learn_w

    return learn_w(modules9, InTaskConfig(episodes=300, seed=0)).modules


@pytest.fixture
def human_frames_without_the_wait(monkeypatch):
    """The env's 'human' frames drawn as ever, without the wait of ``plt.pause``.

    ``plt.pause(1 / render_fps)`` draws the window, then runs the canvas's event loop for the
    interval; under the tests' non-interactive backend (Agg) that loop only sleeps. Gymnasium's
    ``check_env`` makes one 'human' env per call and draws it twice: 0.5 s of sleep a call.
    """
    from matplotlib.backend_bases import FigureCanvasBase

    monkeypatch.setattr(FigureCanvasBase, "start_event_loop", lambda self, timeout=0: None)


CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def _chromium() -> str:
    """The Chromium to drive, or a skip (a failure under MODARB_REQUIRE_BROWSER=1)."""
    missing = None
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing = "the playwright package is not installed (pip install playwright)"
    found = os.environ.get("MODARB_CHROMIUM") or next(
        (p for p in (shutil.which("chromium"), shutil.which("chromium-browser")) if p is not None),
        None,
    )
    if found is None and Path("/usr/bin/chromium").exists():
        found = "/usr/bin/chromium"
    if missing is None and found is None:
        missing = "no chromium binary (apt-get install chromium, or set MODARB_CHROMIUM)"
    if missing is not None:
        if os.environ.get("MODARB_REQUIRE_BROWSER") == "1":
            pytest.fail(f"MODARB_REQUIRE_BROWSER=1 but {missing}")
        pytest.skip(missing)
    return found


@pytest.fixture(scope="module")
def chromium_browser():
    """A headless Chromium (Debian's, driven by Playwright) for one browser test module (it
    closes with the module, so no browser outlives the tests that need it)."""
    exe = _chromium()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=CHROMIUM_FLAGS)
        yield browser
        browser.close()


REQUIRE_EXTRAS = os.environ.get("MODARB_REQUIRE_EXTRAS") == "1"
MISSING_EXTRA = "could not import"
"""How ``pytest.importorskip`` words its skip."""


def _fail_missing_extra(report) -> None:
    if REQUIRE_EXTRAS and report.skipped and MISSING_EXTRA in str(report.longrepr):
        report.outcome = "failed"
        report.longrepr = f"MODARB_REQUIRE_EXTRAS=1, and an extra is missing: {report.longrepr}"


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    """A test file skipped at import for a missing extra (module-level importorskip)."""
    outcome = yield
    _fail_missing_extra(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A test skipped for a missing extra while it runs (importorskip in the test)."""
    outcome = yield
    _fail_missing_extra(outcome.get_result())


# -- Every module of modarb is imported by a whole run ----------------------------------------

TESTS = Path(__file__).resolve().parent
NOT_IMPORTED_BY_TESTS = {"modarb.__main__"}
"""``python -m modarb``: the CLI's tests run it as a child process, whose imports are its own."""


def modarb_modules() -> set[str]:
    """The dotted name of every module of the installed modarb (packages by their name)."""
    root = Path(modarb.__file__).resolve().parent
    names = set()
    for path in root.rglob("*.py"):
        parts = ("modarb", *path.relative_to(root).with_suffix("").parts)
        names.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _imported_modarb_modules() -> set[str]:
    return {n for n in sys.modules if n == "modarb" or n.startswith("modarb.")}


def _is_whole_run(config) -> bool:
    """The run is the whole suite or the whole fast loop: no file or test named, no -k, no
    deselection or last-failed selection, and ``-m`` absent or exactly ``not slow``."""
    whole = config.args_source == pytest.Config.ArgsSource.TESTPATHS or [
        Path(a).resolve() for a in config.args
    ] == [TESTS]
    o = config.option
    return (
        whole
        and o.markexpr in ("", "not slow")
        and not o.keyword
        and not o.deselect
        and not o.ignore
        and not o.ignore_glob
        and not getattr(o, "lf", False)  # the cache plugin's options, absent without it
        and not getattr(o, "stepwise", False)
        and not o.collectonly
        and not o.maxfail
    )


_worker_modules: set[str] = set()
_never_imported: list[str] = []


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    """pytest-xdist: a worker's imported modules reach the controller."""
    _worker_modules.update(getattr(node, "workeroutput", {}).get("modarb_modules", ()))


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    """After a whole run whose tests all passed, every module of modarb but
    :data:`NOT_IMPORTED_BY_TESTS` must have been imported by it (in this process or, with
    pytest-xdist, in one of its workers); else the run fails, naming the modules."""
    config = session.config
    if hasattr(config, "workeroutput"):  # an xdist worker: the controller checks
        config.workeroutput["modarb_modules"] = sorted(_imported_modarb_modules())
        return
    if exitstatus != pytest.ExitCode.OK or not _is_whole_run(config):
        return
    imported = _imported_modarb_modules() | _worker_modules
    _never_imported[:] = sorted(modarb_modules() - NOT_IMPORTED_BY_TESTS - imported)
    if _never_imported:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter):
    if _never_imported:
        terminalreporter.section("modules no test imported", red=True)
        names = ", ".join(_never_imported)
        terminalreporter.line(
            f"this whole run imported no module {names}: give each a test that runs in the "
            "fast loop (docs/contributing.md)",
            red=True,
        )
