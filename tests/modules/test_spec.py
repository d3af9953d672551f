"""Module classes from a spec file (modarb.modules.spec, ``modarb train --classes``) and the
docs' custom-class recipe (docs/modules.md), in Python and as a spec file through the CLI."""

import re
import subprocess
import sys
from pathlib import Path

import pyarrow.compute as pc
import pytest
from typer.testing import CliRunner

from modarb.cli import app
from modarb.modules import ModuleClass, ModuleSet, TrainConfig, load_modules, train_modules
from modarb.modules.classes import ORIGINAL_CLASSES, THESIS_CLASSES
from modarb.modules.spec import BUILTIN_SPECS, read_spec, spec_path, spec_toml

DOC = Path(__file__).parents[2] / "docs" / "modules.md"
PLUGIN = Path(__file__).resolve().parents[1] / "arbitration" / "least_worst.py"
runner = CliRunner()

BUILTIN = {
    "thesis": (THESIS_CLASSES, TrainConfig()),
    "original": (ORIGINAL_CLASSES, TrainConfig.original()),
}


def _doc_block(lang: str) -> str:
    section = DOC.read_text().split("### Defining your own class")[1].split("\n## ")[0]
    return re.search(rf"```{lang}\n(.*?)```", section, re.S).group(1)


@pytest.mark.parametrize("name", BUILTIN_SPECS)
def test_shipped_specs_are_the_built_in_classes(name):
    classes, config = BUILTIN[name]
    spec = read_spec(name)
    assert spec.classes == classes and spec.config == config
    # The shipped file is what spec_toml writes (regenerate it when a default changes).
    title = spec_path(name).read_text().splitlines()[0][2:].split(": modarb train")[0]
    assert spec_path(name).read_text() == spec_toml(classes, config, title)


def read_spec_text(folder: Path, text: str):
    path = folder / "classes.toml"
    path.write_text(text)
    return read_spec(path)


def test_a_written_spec_reads_back(tmp_path):
    odd = ModuleClass("far-prize", reward=3.5, gamma=0.95, plane="prize", vision=4)
    config = TrainConfig(size=6, episodes=3, lam=0.5, schedule="per-placement", seed=7)
    spec = read_spec_text(tmp_path, spec_toml((odd, *THESIS_CLASSES[1:]), config))
    assert spec.classes == (odd, *THESIS_CLASSES[1:]) and spec.config == config


CLASS = '[[class]]\nname = "p"\nreward = 1.0\ngamma = 0.5\n'


@pytest.mark.parametrize(
    "text, said",
    [
        ("", "needs one or more [[class]] tables"),
        ("colour = 1\n" + CLASS, "unknown table(s) or key(s) colour"),
        (CLASS + "colour = 'red'\n", "[[class]] 1: unknown field(s) colour; allowed: name,"),
        (CLASS.replace("0.5", "1.5"), "[[class]] 1: gamma of module class 'p' must be in [0, 1)"),
        (CLASS.replace("0.5", '"0.5"'), "[[class]] 1: gamma must be a finite number, got '0.5'"),
        (CLASS.replace("1.0", "true"), "[[class]] 1: reward must be a finite number, got True"),
        (CLASS.replace("1.0", "nan"), "[[class]] 1: reward must be a finite number, got nan"),
        (CLASS + 'terminal = "no"\n', "[[class]] 1: terminal must be true or false, got 'no'"),
        (CLASS + 'plane = "wall"\n', "plane of module class 'p' must be one of ('prize',"),
        (CLASS + "vision = 2.5\n", "vision must be an integer (leave it out for none), got 2.5"),
        (CLASS + CLASS, "class names must be unique, got ['p', 'p']"),
        ("[train]\nlambda = 2\n" + CLASS, "[train]: lambda must be a number in [0, 1], got 2"),
        ("[train]\nlam = 0.5\n" + CLASS, "[train]: unknown field(s) lam; allowed: size, episodes"),
        ("[train]\nepisodes = 0\n" + CLASS, "[train]: episodes must be an integer >= 1"),
        ("train = 3\n" + CLASS, "train must be a table ([train])"),
        (
            '[train]\nprocedure = "original"\n' + CLASS,
            "vision of module class 'p' must be an integer >= 1 for procedure 'original'",
        ),
        ("[[class]\n", "not valid TOML"),
        (CLASS.replace("gamma = 0.5\n", ""), "[[class]] 1: needs gamma (required: name, reward,"),
        ('[[class]]\nname = "x"\n', "[[class]] 1: needs reward, gamma (required: name, reward, g"),
    ],
)
def test_a_bad_spec_is_one_line_naming_the_field(tmp_path, text, said):
    with pytest.raises(ValueError) as err:
        read_spec_text(tmp_path, text)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("classes file '") and said in msg, msg


def test_replace_keeps_the_new_class_train_seconds_and_saves_a_loadable_file(modules5, tmp_path):
    bold = ModuleClass("bold-prize", reward=50.0, gamma=0.7, plane="prize")
    extra = train_modules([bold], size=5, episodes=2)
    mixed = modules5.replace(extra, "bold-prize", replaces="prize")
    assert set(mixed.train_seconds) == {"bold-prize", "obstacle", "predator"}
    assert mixed.train_seconds["bold-prize"] == extra.train_seconds["bold-prize"]
    back = load_modules(mixed.save(tmp_path / "m.npz"))
    assert back.checksum == mixed.checksum and back.names == ("bold-prize", "obstacle", "predator")
    with pytest.raises(ValueError, match="module class 'obstacle' is already in the set"):
        modules5.replace(modules5, "obstacle", replaces="prize")


def test_a_set_refuses_train_seconds_that_its_file_could_not_hold(modules5):
    with pytest.raises(ValueError, match="train_seconds must be seconds >= 0 per module class"):
        ModuleSet(modules5.classes, modules5.tables, modules5.config, {"gone": 1.0})
    with pytest.raises(ValueError, match="train_seconds must be seconds >= 0"):
        ModuleSet(modules5.classes, modules5.tables, modules5.config, {"prize": -1.0})


def test_train_classes_thesis_is_plain_train(tmp_path):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    small = ["--size", "4", "--episodes", "2", "--seed", "3"]
    assert runner.invoke(app, ["train", "--out", str(a), *small]).exit_code == 0
    res = runner.invoke(app, ["train", "--classes", "thesis", "--out", str(b), *small])
    assert res.exit_code == 0, res.output
    assert load_modules(a).checksum == load_modules(b).checksum


def test_train_classes_original_is_rules_original(tmp_path):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    small = ["--episodes", "1"]
    res = runner.invoke(app, ["train", "--rules", "original", "--out", str(a), *small])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["train", "--classes", "original", "--out", str(b), *small])
    assert res.exit_code == 0, res.output
    assert load_modules(a).checksum == load_modules(b).checksum
    res = runner.invoke(app, ["train", "--classes", "original", "--lambda", "0.5", "--out", str(b)])
    assert res.exit_code == 2
    assert "error: --lambda does not apply to procedure 'original'" in res.stderr


@pytest.mark.parametrize(
    "args, said",
    [
        (["--classes", "thesis", "--rules", "original"], "--rules does not apply with --classes"),
        (["--classes", "nowhere.toml"], "classes file 'nowhere.toml': cannot read it"),
        (["--classes", "{bad}"], "gamma of module class 'p' must be in [0, 1), got 2.0"),
    ],
)
def test_train_refuses_a_bad_spec_before_writing(tmp_path, args, said):
    bad = tmp_path / "bad.toml"
    bad.write_text(CLASS.replace("0.5", "2.0"))
    args = [str(bad) if a == "{bad}" else a for a in args]
    out = tmp_path / "m.npz"
    res = runner.invoke(app, ["train", "--out", str(out), *args])
    assert res.exit_code == 2 and said in res.stderr and res.stderr.count("\n") == 1, res.stderr
    assert not out.exists()


@pytest.fixture
def forget_plugin():
    yield
    for mod in list(sys.modules.values()):
        f = getattr(mod, "__file__", None)
        if f and Path(f).resolve() == PLUGIN:
            mod.forget()
            break


@pytest.mark.slow
def test_the_docs_spec_file_trains_sweeps_replays_and_reports(tmp_path, forget_plugin):
    """docs/modules.md's classes.toml through the CLI: trained (at a small budget), swept
    with two built-in arbitrators and a plugin's, replayed, and reported."""
    spec = tmp_path / "classes.toml"
    spec.write_text(_doc_block("toml"))
    mods, run = tmp_path / "bold.npz", tmp_path / "run"
    res = runner.invoke(
        app, ["train", "--classes", str(spec), "--out", str(mods), "--size", "5", "--episodes", "2"]
    )
    assert res.exit_code == 0, res.output
    ms = load_modules(mods)
    assert ms.names == ("bold-prize", "obstacle", "predator")
    assert ms.by_name("bold-prize").reward == 50.0 and ms.config.lam == 0.8
    grid = ["--maps", "3", "--p-obstacle", "0:0.2:0.1", "--p-chase", "0.5:1:0.5", "--size", "5"]
    arbs = ["--arbitrators", "combination,voting,least-worst", "--plugin", str(PLUGIN)]
    res = runner.invoke(app, ["sweep", "--modules", str(mods), "--out", str(run), *grid, *arbs])
    assert res.exit_code == 0, res.output
    from modarb.experiments import load_trials

    trials = load_trials(run)
    assert trials.num_rows == 3 * 6 * 3
    assert pc.unique(trials["arbitrator"]).to_pylist() == ["combination", "voting", "least-worst"]
    out = tmp_path / "replay.html"
    res = runner.invoke(app, ["replay", "--modules", str(mods), "--size", "5", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "bold-prize" in out.read_text()
    res = runner.invoke(app, ["report", str(run), "--reference", "voting"])
    assert res.exit_code == 0, res.output
    text = (run / "report.md").read_text()
    assert text.startswith("# Arbitrators compared: run\n")  # other classes: no thesis claim
    assert "## Paired differences against Module Voting" in text
    assert "| Least Worst | success (%) |" in text and "| Module Combination | steps |" in text
    assert "bold-prize" in text


@pytest.mark.slow
def test_the_docs_python_recipe_runs_as_written_and_prints_the_documented_table(tmp_path):
    """docs/modules.md's Python recipe, run unchanged (full training, 36,300 trials a row):
    its six printed rows are the table's 'defaults' and 'bold-prize' rows."""
    code = _doc_block("python")
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path
    ).stdout
    printed = re.findall(
        r"^(\w+)\s+(defaults|bold-prize)\s+success\s+([\d.]+)%\s+captured\s+([\d.]+)%\s+"
        r"steps\s+(\d+)$",
        out,
        re.M,
    )
    documented = re.findall(
        r"^\| (\w+) \| (defaults|bold-prize) \| \**([\d.]+) %\** \| ([\d.]+) % \| (\d+) \|$",
        DOC.read_text(),
        re.M,
    )
    assert len(printed) == 6 and printed == documented
