"""The report: the thesis's numbers beside ours, the claims with verdicts, inline figures."""

import base64
import re
from html.parser import HTMLParser

import pytest

from modarb.analysis.report import TITLE, format_headline, write_report
from modarb.analysis.summary import headline

from .helpers import synthetic_trials, write_run


class _Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.sources = []

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.sources.append(dict(attrs)["src"])


def test_report_files(report):
    run, _, _ = report
    assert (run / "report.md").is_file() and (run / "report.html").is_file()
    assert (run / "figures" / "fig8_success.png").is_file()  # drawn because missing


def test_thesis_numbers_stand_beside_ours(report):
    _, md, _ = report
    lines = [line for line in md.splitlines() if line.startswith("| Module Combination: ")]
    assert len(lines) == 4
    assert "| (0, 0.5) | 92.5% |" in lines[0]
    assert "| (0, 1) | 69.14 |" in lines[1]
    assert "| (0.5, 1) | 2.5% |" in lines[2]
    assert "| (0.5, 1) | at least 59.5% |" in lines[3]
    for line in lines:  # ours: estimate [lo, hi], n, a verdict
        assert re.search(
            r"\| -?\d+\.\d+%? \[-?\d+\.\d+, -?\d+\.\d+\] \| \d+ \| "
            r"(agree|differ|inconclusive) \|",
            line,
        ), line


def test_claims_have_tests_and_verdicts(report):
    _, md, _ = report
    for key in "abcde":
        assert re.search(rf"^### \({key}\) .*: (agree|differ|inconclusive)$", md, re.M), key
    assert md.count("What could explain a difference:") == 5
    assert "McNemar exact" in md and "Wilcoxon signed-rank" in md
    assert "easy < 0.833 <= medium < 1.167 <= difficult" in md


def test_setup_headline_and_timings(report):
    _, md, _ = report
    assert "| training time (s) | 1.25 |" in md
    assert '| modules options | {"lam": 0.8, "episodes": 10} |' in md
    assert "| chunk_seconds_total | 1.5 |" in md
    assert "## Headline" in md
    for name in ("Module Combination", "Module Voting", "Module Selection"):
        assert re.search(rf"^\| {name} \| 120 \| \d+\.\d% \[", md, re.M), name


def test_html_has_the_text_and_inline_figures(report):
    _, _, page = report
    images = _Images()
    images.feed(page)
    assert len(images.sources) == 7  # Figures 4, 5, 7-10 and the aggregates
    for src in images.sources:
        assert src.startswith("data:image/png;base64,")
        assert base64.b64decode(src.split(",", 1)[1])[:4] == b"\x89PNG"
    assert "at least 59.5%" in page and "What could explain a difference" in page
    assert "<table>" in page and "figures/" not in page  # self-contained


@pytest.mark.slow
def test_a_grid_without_some_quoted_settings_says_so(tmp_path):
    trials = synthetic_trials(
        arbitrators=("combination", "selection", "voting"), p_obstacle=(0.0, 0.1),
        p_chase=(0.5, 0.6), maps=4,
    )  # fmt: skip
    md = write_report(write_run(tmp_path / "run", trials)).read_text()
    assert md.startswith(f"# {TITLE}\n")
    assert md.count("not in grid") == 3
    assert "setting (p_obstacle 0, p_chase 1) of combination is not in this run" in md
    assert "(c) selection is the worst overall" in md


@pytest.mark.slow
def test_a_run_that_is_not_the_thesis_s_makes_no_thesis_claim(tmp_path):
    """Two arbitrators on a grid the thesis quotes nothing at: a comparison, titled by the
    run, with paired differences against the reference and no thesis number or claim."""
    trials = synthetic_trials(p_obstacle=(0.1, 0.2), p_chase=(0.6, 0.7), maps=4)
    md = write_report(write_run(tmp_path / "run", trials)).read_text()
    assert md.startswith("# Arbitrators compared: run\n") and TITLE not in md
    assert "thesis's claims" not in md and "The thesis's numbers" not in md
    assert "## Paired differences against Module Combination" in md
    assert re.search(r"^\| Module Voting \| success \(%\) \| [+-]\d+\.\d+ pts \[", md, re.M)


def test_format_headline_is_aligned_text():
    text = format_headline(headline(synthetic_trials(maps=5)))
    lines = text.splitlines()
    assert lines[0].startswith("arbitrator") and len(lines) == 3
    assert lines[1].startswith("Module Combination") and lines[2].startswith("Module Voting")
    assert lines[0].index("trials") == lines[1].index("20")  # columns line up


def test_bad_extra_is_rejected(tmp_path):
    run = write_run(tmp_path / "run", synthetic_trials(maps=2))
    with pytest.raises(ValueError, match="extra must be a dict"):
        write_report(run, extra=["not", "a", "dict"])


def test_aggregate_section_with_intervals(report):
    run, md, _ = report
    section = md.split("## Aggregate statistics", 1)[1].split("\n## ", 1)[0]
    assert "over the 120 settings" not in section  # 4 settings, one seed
    assert "4 settings and one training seed" in section
    for name in ("Module Combination", "Module Voting", "Module Selection"):
        for stat in ("mean", "median", "IQM"):
            assert re.search(
                rf"^\| {name} \| {stat} \| \d+\.\d% \| \[\d+\.\d, \d+\.\d\] \|$", section, re.M
            ), (name, stat)
    assert re.search(r"^\| P\(Module Combination > Module Voting\) \| 0\.\d\d \| \[", section, re.M)
    assert (run / "figures" / "aggregates.png").is_file()
    csv = (run / "aggregates.csv").read_text().splitlines()
    assert csv[0] == '"statistic","arbitrator","other","value","lo","hi"'
    assert len(csv) == 1 + 3 * 3 + 3  # three statistics per arbitrator, three pairs


@pytest.mark.slow
def test_seed_runs_join_the_aggregates(tmp_path):
    from modarb.analysis.aggregate import aggregate, success_scores

    runs = [
        write_run(tmp_path / f"s{k}", synthetic_trials(maps=8, seed=k), modules=_modules(k))
        for k in range(3)
    ]
    md = write_report(runs[0], seed_runs=runs[1:]).read_text()
    section = md.split("## Aggregate statistics", 1)[1].split("\n## ", 1)[0]
    assert "3 training seeds" in section and "CI over training seeds |" in section
    from modarb.analysis.run import load_run

    want = aggregate(
        success_scores([load_run(r).trials for r in runs]).values, over="settings+seeds"
    ).iqm["voting"]
    assert f"| Module Voting | IQM | {100 * want.value:.1f}% | [{100 * want.lo:.1f}, " in section
    other = write_run(
        tmp_path / "other", synthetic_trials(maps=8, p_chase=(0.5,)), modules=_modules(9)
    )
    with pytest.raises(ValueError, match="share a grid"):
        write_report(runs[0], seed_runs=[other])


def _modules(k: int) -> dict:
    """A manifest's ``modules`` entry with a checksum of its own per ``k``."""
    return {"path": None, "checksum": f"{k:x}" * 64, "size": 9}


def test_seed_runs_must_play_other_modules(tmp_path):
    runs = [write_run(tmp_path / f"s{k}", synthetic_trials(maps=4, seed=k)) for k in range(2)]
    with pytest.raises(ValueError, match=r"seed_runs: .*s1 played the same modules as .*s0"):
        write_report(runs[0], seed_runs=runs[1:])
    assert not (runs[0] / "report.md").exists()


def test_report_cli_refuses_a_bad_seed_run_before_writing(tmp_path):
    from typer.testing import CliRunner

    from modarb.cli import app

    run = write_run(tmp_path / "s0", synthetic_trials(maps=4, seed=0), modules=_modules(0))
    other = write_run(
        tmp_path / "other", synthetic_trials(maps=4, p_chase=(0.5,)), modules=_modules(1)
    )
    out = tmp_path / "out"
    result = CliRunner().invoke(
        app, ["report", str(run), "--seed-run", str(other), "--out", str(out)]
    )
    assert result.exit_code == 2 and "share a grid" in result.output
    assert not out.exists() or not any(out.iterdir())


def test_html_shows_no_literal_markdown_marks(report):
    from modarb.analysis.document import inline_html

    _, md, page = report
    assert "`" not in page and "**" not in page
    assert inline_html("run `modarb plot` for **all** <figures>") == (
        "run <code>modarb plot</code> for <strong>all</strong> &lt;figures&gt;"
    )
