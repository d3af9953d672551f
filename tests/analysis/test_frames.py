"""``modarb.load_run``: a run's trials and summary as pandas DataFrames, as the README shows."""

import re
import sys
from pathlib import Path

import pandas as pd
import pytest

import modarb
from modarb.analysis.run import load_run
from modarb.analysis.summary import summarize

from .helpers import synthetic_trials, write_run

README = Path(__file__).parents[2] / "README.md"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return write_run(tmp_path_factory.mktemp("f") / "run", synthetic_trials(maps=5))


def test_load_run_gives_the_trials_and_summary_as_dataframes(run_dir):
    run = modarb.load_run(run_dir)
    stored = load_run(run_dir)
    assert isinstance(run.trials, pd.DataFrame) and isinstance(run.summary, pd.DataFrame)
    assert run.trials.equals(stored.trials.to_pandas())
    assert run.summary.equals(summarize(stored.trials).to_pandas())
    assert len(run.trials) == 2 * 4 * 5 and len(run.summary) == 2 * 4
    assert run.manifest["config"]["maps"] == 5 and run.path == Path(run_dir)


def test_the_readme_snippet_runs(run_dir, capsys, monkeypatch):
    block = README.read_text().split("Your own analysis of a run, in pandas")[1]
    code = re.search(r"```python\n(.*?)```", block, re.S).group(1)
    monkeypatch.chdir(run_dir.parent)
    exec(compile(code.replace('"runs/mine"', f'"{run_dir.name}"'), "README", "exec"), {})
    out = capsys.readouterr().out
    assert "combination" in out and "voting" in out and "p_obstacle" in out


def test_a_bad_folder_is_one_line(tmp_path):
    with pytest.raises(ValueError, match=r"run folder '.*nothing' does not exist"):
        modarb.load_run(tmp_path / "nothing")


def test_without_pandas_it_says_what_to_install(run_dir, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"pip install 'modarb\[pandas\]'"):
        modarb.load_run(run_dir)
