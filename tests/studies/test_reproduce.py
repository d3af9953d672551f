"""``modarb reproduce`` and ``modarb plot`` end to end, on a tiny budget (2 x 2 grid, 3 maps)."""

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from modarb.cli import app
from modarb.modules import load_modules, train_modules
from modarb.modules.original import import_original
from modarb.studies.reproduce import reproduce

runner = CliRunner()
TINY = ["--maps", "3", "--p-obstacle", "0,0.5", "--p-chase", "0.5,1.0"]
TINY += ["--ablation-maps", "20", "--train-seeds", "0:2", "--sweep-seeds", "0:2"]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "out"
    result = runner.invoke(app, ["reproduce", "--out", str(out), *TINY])
    assert result.exit_code == 0, result.output
    return out, result


@pytest.mark.slow
def test_reproduce_writes_everything(reproduced):
    out, result = reproduced
    for part in ("original", "standard", "trained/seed-0", "trained/seed-1"):
        run = out / part / "run"
        for name in ("trials.parquet", "manifest.json"):
            assert (run / name).is_file(), (part, name)
        assert (out / part / "modules.npz").is_file()
    assert (out / "trained" / "seed-0" / "run" / "summary.csv").is_file()
    for part in ("original", "standard"):
        run = out / part / "run"
        for name in ("summary.parquet", "summary.csv", "report.md", "report.html"):
            assert (run / name).is_file(), (part, name)
        assert len(list((run / "figures").glob("fig*.png"))) == 6
    for name in ("report.md", "report.html", "ablation.csv", "voting.csv"):
        assert (out / name).is_file(), name
    original = pq.read_table(out / "original" / "run" / "trials.parquet")
    assert original.num_rows == 3 * 4 * 3  # arbitrators x settings x maps
    # The original run plays the chase probability, the thesis's axis minus 0.5.
    assert sorted(set(original.column("p_chase").to_pylist())) == [0.0, 0.5]
    standard = pq.read_table(out / "standard" / "run" / "trials.parquet")
    assert sorted(set(standard.column("p_chase").to_pylist())) == [0.5, 1.0]
    stdout = result.stdout
    assert "Settings that differ from the published tables" in stdout
    assert "original tables" in stdout and "trained by modarb, seed 0" in stdout
    assert "swap capture" in stdout and "all of the text" in stdout and "unedited Q3" in stdout
    assert "The thesis's claims" in stdout and "original, published reward" in stdout
    # The claims over the two sweep seeds: each run played again with seed 1.
    assert "The claims over sweep seeds" in stdout
    for part in ("original", "standard"):
        seed_run = out / part / "sweep-seeds" / "seed-1" / "run"
        assert pq.read_table(seed_run / "trials.parquet").num_rows == original.num_rows
    table = (out / "claims_over_seeds.csv").read_text().splitlines()
    assert table[0] == '"run","claim","seed 0","seed 1","combined","seed-sensitive"'
    assert len(table) == 1 + 2 * 5  # two runs, five claims
    md = (out / "original" / "run" / "report.md").read_text()
    assert "Beside the published tables of the original experiment" in md
    assert "| (0, 0.5) | 92.5% |" in md  # read on the thesis's axis
    overview = (out / "report.md").read_text()
    assert "## Against the published tables" in overview
    assert "## Which differences explain the gap" in overview
    assert "## Greedy or softmax voting" in overview
    assert "## The claims over sweep seeds" in overview
    # The imported tables are the package's.
    assert load_modules(out / "original" / "modules.npz").checksum == import_original().checksum


@pytest.mark.slow
def test_reproduce_again_reuses_modules_and_runs(reproduced):
    out, _ = reproduced
    before = (out / "original" / "run" / "trials.parquet").stat().st_mtime_ns
    result = runner.invoke(app, ["reproduce", "--out", str(out), *TINY])
    assert result.exit_code == 0, result.output
    assert f"modules: reusing {out / 'standard' / 'modules.npz'}" in result.stderr
    assert (out / "original" / "run" / "trials.parquet").stat().st_mtime_ns == before


@pytest.mark.slow
def test_reproduce_again_keeps_an_analysis_nothing_changed_for(reproduced):
    out, _ = reproduced
    run = out / "original" / "run"
    runner.invoke(app, ["reproduce", "--out", str(out), *TINY])  # the stamps are written
    report = (run / "report.md").stat().st_mtime_ns
    result = runner.invoke(app, ["reproduce", "--out", str(out), *TINY])
    assert result.exit_code == 0, result.output
    assert "original: summary, figures and report are up to date" in result.stderr
    assert (run / "report.md").stat().st_mtime_ns == report
    # A file of the analysis gone: it is redone.
    (run / "figures" / "fig8_success.png").unlink()
    result = runner.invoke(app, ["reproduce", "--out", str(out), *TINY])
    assert "original: summary, figures and report are up to date" not in result.stderr
    assert (run / "figures" / "fig8_success.png").is_file()


@pytest.mark.slow
def test_plot_redraws_from_the_stored_run(reproduced):
    out, _ = reproduced
    fig = out / "original" / "run" / "figures" / "fig7_cum_reward.png"
    fig.unlink()
    result = runner.invoke(app, ["plot", str(out / "original" / "run")])
    assert result.exit_code == 0, result.output
    assert fig.is_file() and f"figure:  {fig}" in result.stdout


def test_plot_and_reproduce_errors_are_one_line(tmp_path):
    result = runner.invoke(app, ["plot", str(tmp_path / "missing")])
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        f"error: run folder {str(tmp_path / 'missing')!r} does not exist"
    ]
    result = runner.invoke(app, ["reproduce", "--out", str(tmp_path / "x"), "--maps", "0"])
    assert result.exit_code == 2 and "maps must be an integer >= 1" in result.output
    assert not (tmp_path / "x").exists()


QUICK = {"maps": 1, "p_obstacle": "0.5", "p_chase": "1.0", "ablation_maps": 0, "sweep_seeds": 0}


@pytest.mark.slow
def test_other_modules_are_retrained_unless_a_run_uses_them(tmp_path):
    out = tmp_path / "out"
    (out / "standard").mkdir(parents=True)
    train_modules(size=9, episodes=1).save(out / "standard" / "modules.npz")
    (out / "standard" / "run").mkdir()
    with pytest.raises(ValueError, match="other training options"):
        reproduce(out, trained=False, **QUICK)
    (out / "standard" / "run").rmdir()
    lines = []
    result = reproduce(out, trained=False, progress=lines.append, **QUICK)
    assert not result.modules_reused and any("retraining" in line for line in lines)
    assert result.headline.num_rows == 3


@pytest.mark.slow
def test_train_seed_is_used_and_changes_the_modules(tmp_path):
    a = reproduce(tmp_path / "a", train_seeds=1, trained=False, **QUICK)
    b = reproduce(tmp_path / "b", trained=False, **QUICK)
    ma = load_modules(tmp_path / "a" / "standard" / "modules.npz")
    mb = load_modules(tmp_path / "b" / "standard" / "modules.npz")
    assert ma.config.seed == 1 and mb.config.seed == 0
    assert ma.checksum != mb.checksum
    assert a.published and b.published
    # Asking the first folder for another training seed retrains only while no run uses it.
    with pytest.raises(ValueError, match="other training options"):
        reproduce(tmp_path / "a", train_seeds=2, trained=False, **QUICK)


@pytest.mark.slow
def test_training_seeds_fold_into_the_standard_aggregates(reproduced):
    """With --train-seeds 0:2 the standard run is played with training seeds 0 and 1; the
    second's run lands in standard/seed-1/ and the standard report's aggregates fold it."""
    out, _ = reproduced
    assert (out / "standard" / "seed-1" / "run" / "trials.parquet").is_file()
    assert (out / "standard" / "seed-1" / "run" / "summary.csv").is_file()
    assert not (out / "standard" / "seed-2").exists()
    md = (out / "standard" / "run" / "report.md").read_text()
    assert "2 training seeds" in md and "CI over training seeds" in md


@pytest.mark.slow
def test_train_seeds_option(tmp_path):
    out = tmp_path / "out"
    grid = ["--maps", "2", "--p-obstacle", "0,0.5", "--p-chase", "0.5,1.0", "--ablation-maps", "0"]
    grid += ["--seed", "0"]  # (the option --sweep-seeds replaces: one sweep seed)
    result = runner.invoke(app, ["reproduce", "--out", str(out), *grid, "--train-seeds", "3:5"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (out / "trained").iterdir()) == ["seed-3", "seed-4"]
    assert sorted(p.name for p in (out / "standard").glob("seed-*")) == ["seed-4"]
    assert load_modules(out / "standard" / "modules.npz").config.seed == 3
    assert "2 training seeds" in (out / "standard" / "run" / "report.md").read_text()
    bad = runner.invoke(app, ["reproduce", "--out", str(out), *grid, "--train-seeds", "2:2"])
    assert bad.exit_code == 2 and "train_seeds must be distinct integers" in bad.output
    old = runner.invoke(app, ["reproduce", "--out", str(out), *grid, "--train-seed", "1"])
    assert old.exit_code == 2 and "--train-seed was replaced by --train-seeds" in old.output
    both = runner.invoke(
        app, ["reproduce", "--out", str(out), *grid, "--seed", "1", "--sweep-seeds", "0:2"]
    )
    assert both.exit_code == 2 and "not both" in both.output


@pytest.mark.slow
def test_plot_style_option(reproduced):
    out, _ = reproduced
    run = out / "standard" / "run"
    heat = (run / "figures" / "fig8_success.png").read_bytes()
    result = runner.invoke(app, ["plot", str(run), "--style", "3d"])
    assert result.exit_code == 0, result.output
    assert (run / "figures" / "fig8_success.png").read_bytes() != heat
    md = (run / "report.md").read_text()
    assert "Figure 8 (ours): Success rate of every arbitrator: (a) over p_obstacle" in md
    assert "(a) one heatmap per arbitrator" not in md
    bad = runner.invoke(app, ["plot", str(run), "--style", "flat"])
    assert bad.exit_code == 2 and "style must be one of heatmap, 3d" in bad.output


@pytest.mark.slow
def test_rerun_rewrites_only_what_its_facts_changed(tmp_path):
    """The first run trains the standard modules, the second reuses them: the standard
    report's Setup describes them in the same words (their recorded training time), so its
    summary, figures and report stay as they were, and the overview's records come back
    from reproduce.stamp unchanged. A third run changes nothing at all."""
    out = tmp_path / "out"
    opts = {**QUICK, "ablation_maps": 5, "train_seeds": (0,)}
    first = reproduce(out, **opts)
    run = out / "standard" / "run"
    pictures = sorted((run / "figures").glob("*.png"))
    kept = {p: p.stat().st_mtime_ns for p in [*pictures, run / "summary.parquet"]}
    seconds = sum(load_modules(out / "standard" / "modules.npz").train_seconds.values())
    row = f"| modules | trained by modarb in {seconds:.2f} s (as its modules file records) |"
    report = (run / "report.md").read_bytes()
    assert row in report.decode()
    kept[run / "report.md"] = (run / "report.md").stat().st_mtime_ns
    overview = (out / "report.md").read_bytes()
    lines: list[str] = []
    second = reproduce(out, progress=lines.append, **opts)
    assert any(line.startswith("modules: reusing") for line in lines)
    assert (
        "standard: summary, figures and report are up to date (nothing they read changed)" in lines
    )
    assert "overview: counts, voting, ablation, claims and report are up to date" in lines
    assert not any(line.startswith("ablation:") for line in lines)  # not replayed
    assert (run / "report.md").read_bytes() == report
    assert {p: p.stat().st_mtime_ns for p in kept} == kept
    assert (out / "report.md").read_bytes() == overview
    for name in ("published", "ablation", "claims", "voting"):
        assert repr(getattr(second, name)) == repr(getattr(first, name)), name  # nan too
    lines.clear()
    reproduce(out, progress=lines.append, **opts)
    assert "standard: summary, figures and report are up to date (nothing they read changed)" in (
        lines
    )
    # A file of the overview gone: it is computed and written again.
    (out / "ablation.csv").unlink()
    lines.clear()
    reproduce(out, progress=lines.append, **opts)
    assert any(line.startswith("ablation:") for line in lines)
    assert (out / "ablation.csv").is_file() and (out / "report.md").read_bytes() == overview
    # Another sweep seed changes the overview (its claims over seeds) but not what the
    # ablation and the voting replay read: both are kept.
    lines.clear()
    again = reproduce(out, progress=lines.append, **{**opts, "sweep_seeds": (0, 1)})
    assert "ablation: kept (its modules, maps, seed and code are as before)" in lines
    assert not any(line.startswith(("ablation: each", "voting:")) for line in lines), lines
    assert repr(again.ablation) == repr(first.ablation) and again.over_seeds["rows"]


@pytest.mark.slow
def test_the_worker_process_changes_no_file(tmp_path, monkeypatch):
    """On two cores worker processes compile the engine and analyse the runs; on one
    core reproduce does it all itself: the same summaries, figures and records."""
    import os

    opts = {**QUICK, "ablation_maps": 5, "train_seeds": (0, 1)}
    lines: list[str] = []
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    a = reproduce(tmp_path / "a", progress=lines.append, **opts)
    assert any("in a worker process" in line for line in lines)
    assert not any("in the worker process (" in line for line in lines), lines  # none failed
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    lines.clear()
    b = reproduce(tmp_path / "b", progress=lines.append, **opts)
    assert not any("in a worker process" in line for line in lines)
    files = [
        p.relative_to(tmp_path / "a")
        for p in sorted((tmp_path / "a").rglob("*"))
        if p.suffix in (".png", ".csv")
    ]
    assert len([f for f in files if f.suffix == ".png"]) >= 10
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    for name in ("published", "ablation", "claims", "voting"):
        assert repr(getattr(a, name)) == repr(getattr(b, name)), name
    assert a.figures == [tmp_path / "a" / f.relative_to(tmp_path / "b") for f in b.figures]


@pytest.mark.slow
def test_an_edited_stamp_or_table_of_the_overview_is_computed_again(tmp_path):
    """reproduce.stamp's records and the files it lists carry digests: an edited record
    (a published count) or an edited ablation.csv is not trusted, and the next run computes
    the overview again, so the command's words and report.md agree."""
    import json

    out = tmp_path / "out"
    opts = {**QUICK, "ablation_maps": 5, "trained": False, "train_seeds": (0,)}
    first = reproduce(out, **opts)
    stamp = out / "reproduce.stamp"
    body = json.loads(stamp.read_text())
    assert set(body["files"]) >= {"report.md", "ablation.csv", "voting.csv"}
    body["records"]["published"][0]["trials"] = 99
    stamp.write_text(json.dumps(body, indent=1))
    lines: list[str] = []
    again = reproduce(out, progress=lines.append, **opts)
    assert (
        "overview: the records in reproduce.stamp changed since it was written; computing it again"
        in lines
    )
    assert "overview: counts, voting, ablation, claims and report are up to date" not in lines
    assert repr(again.published) == repr(first.published)
    assert json.loads(stamp.read_text())["records"]["published"] == json.loads(
        json.dumps(first.published)
    )
    table = (out / "ablation.csv").read_text()
    (out / "ablation.csv").write_text(table.replace(",", ";", 3))
    lines.clear()
    reproduce(out, progress=lines.append, **opts)
    assert "overview: ablation.csv changed since it was written; computing it again" in lines
    assert any(line.startswith("ablation:") for line in lines)
    assert (out / "ablation.csv").read_text() == table
    lines.clear()
    reproduce(out, progress=lines.append, **opts)
    assert "overview: counts, voting, ablation, claims and report are up to date" in lines


def test_a_second_reproduction_into_a_folder_in_use_is_refused_before_it_trains(tmp_path):
    from modarb.experiments.storage import take_lock
    from modarb.studies.reproduce import REPRODUCE_LOCK

    out = tmp_path / "out"
    out.mkdir()
    held = take_lock(out, REPRODUCE_LOCK, "reproduce")  # as a running reproduction holds it
    try:
        with pytest.raises(ValueError, match="is in use by another running reproduce"):
            reproduce(out, **QUICK)
    finally:
        held.close()
    assert [p.name for p in out.iterdir()] == [REPRODUCE_LOCK]  # nothing trained or written


@pytest.mark.parametrize(
    "options, message",
    [
        ({"ablation_maps": 10**12}, "ablation_maps must be an integer >= 0 and <= 1,000,000"),
        ({"train_seeds": "0:1000000000000"}, "train_seeds: '0:1000000000000' is 1,000,000,000,000"),
        ({"train_seeds": str(2**63)}, "train_seeds must be below 2**63 - 16"),
        ({"sweep_seeds": tuple(range(101))}, "sweep_seeds: 101 seeds, more than 100"),
        ({"trained": 1}, "trained must be true or false, got 1"),
    ],
)
def test_sizes_beyond_the_bounds_are_refused_before_any_work(tmp_path, options, message):
    with pytest.raises(ValueError, match=message.replace("*", r"\*")):
        reproduce(tmp_path / "out", **{**QUICK, **options})
    assert not (tmp_path / "out").exists()


def test_the_command_refuses_the_options_it_replaced_in_one_line(tmp_path):
    result = runner.invoke(
        app, ["reproduce", "--out", str(tmp_path / "o"), "--trained-seeds", str(10**12)]
    )
    assert result.exit_code == 2
    assert result.stderr.strip() == (
        "error: trained_seeds: --trained-seeds was replaced by --train-seeds (the same seeds "
        "for every module set) and --skip-trained (no runs under the original procedure)"
    )
    result = runner.invoke(
        app, ["reproduce", "--out", str(tmp_path / "o"), "--trained-seeds", "0:2"]
    )
    assert result.exit_code == 2 and "--trained-seeds was replaced by" in result.stderr
    assert not (tmp_path / "o").exists()


def test_the_plan_lists_every_step_and_runs_nothing(tmp_path):
    out = tmp_path / "o"
    result = runner.invoke(
        app,
        ["reproduce", "--out", str(out), "--plan", "--train-seeds", "0:2", "--sweep-seeds", "5,6"],
    )
    assert result.exit_code == 0, result.output
    import re

    names = [
        m.group(1) for m in re.finditer(r"^ *\d+\. (.+?)(?: \[worker\])?$", result.stdout, re.M)
    ]
    assert names[:2] == ["compile engine", "compile here"]
    for name in ("train standard seed 1", "train original seed 0", "sweep original",
                 "analyse original", "sweep standard seed 1", "sweep trained seed 1",
                 "sweep original, sweep seed 6", "sweep standard, sweep seed 6"):  # fmt: skip
        assert name in names, name
    assert "sweep original, sweep seed 5" not in names  # seed 5 plays every run itself
    assert names[-1] == "overview"
    assert not out.exists()


def test_every_analysis_comes_after_the_sweeps_it_reads(tmp_path):
    """A run is analysed once its sweep and those folded into it are stored (in the worker,
    an analysis started earlier would find the run incomplete)."""
    from modarb.studies.reproduce import ReproduceConfig, plan

    steps = {s.name: s for s in plan(ReproduceConfig(tmp_path / "o", train_seeds="0:3"))}
    assert set(steps["analyse original"].needs()) >= {"sweep original", "import analyses"}
    assert set(steps["analyse standard"].needs()) >= {
        "sweep standard", "sweep standard seed 1", "sweep standard seed 2", "standard facts"
    }  # fmt: skip
    overview = set(steps["overview"].needs())
    assert {n for n in steps if n.startswith("sweep ")} <= overview
    assert not (tmp_path / "o").exists()  # a plan writes nothing
