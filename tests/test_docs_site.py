"""The documentation site: mkdocs builds docs/*.md with no warning, the README is its home
page, and the package metadata files are in place."""

import importlib.util
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs_hooks.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site built with ``mkdocs build --strict``, and what the build printed."""
    pytest.importorskip("mkdocs")  # the docs extra (CI has it: MODARB_REQUIRE_EXTRAS=1)
    out = tmp_path_factory.mktemp("site")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    return out, done.returncode, done.stdout + done.stderr


@pytest.mark.slow  # mkdocs builds the whole site: an end-to-end run
def test_mkdocs_builds_strict_with_no_warning(site):
    out, code, log = site
    assert code == 0, log
    assert not re.search(r"^(WARNING|ERROR)\b", log, flags=re.MULTILINE), log
    assert (out / "index.html").is_file()


_LOADS = re.compile(
    r"<(?:link|script|img|iframe|source|video|audio|embed)\b[^>]*\b(?:src|href)=[\"']?"
    r"(?:https?:)?//|url\(\s*[\"']?(?:https?:)?//|@import\s+[\"']?(?:https?:)?//",
    re.I,
)
"""What makes a page load something from another host: a resource element's address, a CSS
``url(...)`` or ``@import`` (links in the text, ``<a href>``, load nothing)."""


@pytest.mark.slow
def test_the_site_loads_nothing_from_the_internet(site):
    """Offline: no page, style sheet or inline style loads an external address (no web
    fonts: ``theme.font: false``)."""
    out, _, _ = site
    pages = sorted(out.rglob("*.html")) + sorted(out.rglob("*.css"))
    assert len(pages) > 10
    for path in pages:
        text = path.read_text(encoding="utf-8")
        hit = _LOADS.search(text)
        assert hit is None, f"{path.relative_to(out)}: {text[hit.start() : hit.start() + 120]}"
        assert "fonts.googleapis" not in text and "fonts.gstatic" not in text, path
    assert _LOADS.search('<link rel="stylesheet" href="https://fonts.googleapis.com/css">')


@pytest.mark.slow
def test_the_api_reference_is_built_from_the_docstrings(site):
    out, _, _ = site
    api = (out / "api" / "index.html").read_text(encoding="utf-8")
    for name in ("modarb.modules.artifact.ModuleSet", "modarb.engine.run_trials",
                 "modarb.analysis.report.write_report", "modarb.env.PredatorPrizeEnv"):  # fmt: skip
        assert f'id="{name}"' in api, name
    # A docstring's own words, rendered.
    assert "Read a spec file (or a built-in spec&#39;s name)" in api or (
        "Read a spec file (or a built-in spec's name)" in api
    )


@pytest.mark.slow
def test_every_docs_page_is_in_the_site(site):
    out, _, _ = site
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert (out / page.stem / "index.html").is_file(), page.name
    assert (out / "changelog" / "index.html").is_file()


@pytest.mark.slow
def test_the_home_page_is_the_readme_with_working_links(site):
    out, _, _ = site
    home = (out / "index.html").read_text(encoding="utf-8")
    assert "modarb is a Python library and command-line tool" in home
    assert 'href="domain/"' in home  # README's docs/domain.md, as a page of the site
    for src in re.findall(r'<img[^>]* src="([^"]+)"', home):
        assert (out / src).is_file(), src
    assert not (ROOT / "docs" / "index.md").exists()  # no copy of the README in docs/


def test_readme_links_are_rewritten_and_foreign_files_refused(tmp_path):
    hooks = _hooks()
    (tmp_path / "README.md").write_text(
        "See [rules](docs/domain.md#outcomes), ![fig](docs/images/a.png), [log](CHANGELOG.md),"
        " [web](https://example.org/x.md) and [top](#modarb).\n"
    )
    text = hooks.page_text(tmp_path, "README.md")
    assert text == (
        "See [rules](domain.md#outcomes), ![fig](images/a.png), [log](changelog.md),"
        " [web](https://example.org/x.md) and [top](#modarb).\n"
    )
    (tmp_path / "README.md").write_text("the [bench](benchmarks/bench.py)\n")
    with pytest.raises(ValueError, match=r"benchmarks/bench\.py"):
        hooks.page_text(tmp_path, "README.md")


def test_package_metadata_files():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["license"] == {"text": "MIT"}
    assert "MIT License" in (ROOT / "LICENSE").read_text().splitlines()[0]
    assert {"mkdocs>=1.6,<2", "mkdocs-material>=9.5,<10", "mkdocstrings[python]>=0.25,<2"} <= set(
        meta["optional-dependencies"]["docs"]
    )
    assert any(d.startswith("tensorboard") for d in meta["optional-dependencies"]["baselines"])
    minor = f"Programming Language :: Python :: {sys.version_info[0]}.{sys.version_info[1]}"
    assert minor in meta["classifiers"]  # the Python that runs the tests is declared
    cff = (ROOT / "CITATION.cff").read_text()
    assert cff.startswith("cff-version: 1.2.0\n")
    assert f"version: {meta['version']}\n" in cff
    assert "title: Action selection in modular reinforcement learning" in cff
    assert (ROOT / "CHANGELOG.md").read_text().startswith("# Changelog\n")
