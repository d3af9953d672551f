"""The reproduction report: our results beside the thesis's, as Markdown and HTML.

:func:`write_report` reads a stored run (never reruns a trial) and writes ``report.md``
(figures linked from ``figures/``) and ``report.html`` (the same text, figures inline as
base64 PNG, one self-contained file). Sections: Setup (the run's config, modules, timings
and any ``extra`` facts from the caller), Headline (per arbitrator, every setting pooled),
the thesis's stated numbers beside ours, for a run under the original rules its comparison
with the published result tables (:mod:`modarb.analysis.published`), the qualitative claims
of Chapter 4, 5 with their paired tests and verdicts (:mod:`modarb.analysis.claims`), the
figures and a note on method.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa

from modarb._atomic import atomic_write
from modarb.analysis import document as doc
from modarb.analysis._memo import derived
from modarb.analysis.claims import (
    THESIS_VALUES,
    band_description,
    check_claims,
    check_values,
    corner_region,
    settings_of,
)
from modarb.analysis.compare import ALPHA, pooled_test
from modarb.analysis.figures import (
    FIG5,
    FIGURES,
    check_reference,
    difference_grid,
    draw_run,
)
from modarb.analysis.metrics import (
    CUM_REWARD,
    MIN_N,
    PERC_COLLECTED_FAILED,
    STEPS_SUCCESS,
    SUCCESS,
)
from modarb.analysis.plotstyle import check_style, display_name, shown_as
from modarb.analysis.run import Run, load_run, on_thesis_axis, rules_of
from modarb.analysis.summary import headline, summarize
from modarb.analysis.text import estimate, is_percent
from modarb.arbitration import THESIS_ARBITRATORS

if TYPE_CHECKING:
    from modarb.analysis.joint import Joint

TITLE = "Reproduction of 'Action Selection in Modular Reinforcement Learning'"
"""The title of a thesis run's report (:func:`is_thesis_run`)."""
COMPARISON_TITLE = "Arbitrators compared"
"""The title of any other run's report (followed by the run folder's name)."""
THESIS_CLASS_NAMES = ("prize", "obstacle", "predator")


def is_thesis_run(run: Run) -> bool:
    """Whether ``run`` is one the thesis's numbers and claims speak of: it plays the thesis's
    three arbitrators (combination, selection, voting), at least one setting the thesis
    quotes a number at (on the thesis's p_chase axis), and, where the manifest names them,
    modules of the thesis's three classes (prize, obstacle, predator). Its report is
    titled as the reproduction and tests the claims; any other run's report compares its
    arbitrators with a reference and makes no claim of the thesis's."""
    if not all(a in run.arbitrators for a in THESIS_ARBITRATORS):
        return False
    mods = run.manifest.get("modules")
    classes = mods.get("classes") if isinstance(mods, dict) else None
    if isinstance(classes, list) and sorted(map(str, classes)) != sorted(THESIS_CLASS_NAMES):
        return False
    quoted = {(v.p_obstacle, v.p_chase) for v in THESIS_VALUES}
    return bool(quoted & set(settings_of(on_thesis_axis(run).trials)))


def _value(table: pa.Table, row: int, col: str) -> float:
    v = table.column(col)[row].as_py()
    return math.nan if v is None else float(v)


def headline_rows(
    table: pa.Table, order: Sequence[str] | None = None
) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the headline table (from :func:`~modarb.analysis.summary.headline`),
    the arbitrators in ``order`` (default: the table's)."""
    header = [
        "arbitrator",
        "trials",
        "success rate [95% CI]",
        "cum_reward [95% CI]",
        "steps to succeed [95% CI]",
        "collected in failures [95% CI]",
        "captured",
        "truncated",
    ]
    names = table.column("arbitrator").to_pylist()
    rank = {a: i for i, a in enumerate(order or ())}
    rows = []
    for r in sorted(range(table.num_rows), key=lambda r: rank.get(names[r], len(rank) + r)):
        cells = [
            display_name(names[r]),
            str(table.column("n")[r].as_py()),
        ]
        for m in (SUCCESS, CUM_REWARD, STEPS_SUCCESS, PERC_COLLECTED_FAILED):
            cells.append(
                estimate(
                    m,
                    _value(table, r, m.mean_col),
                    _value(table, r, m.lo_col),
                    _value(table, r, m.hi_col),
                )
            )
        cells += [
            f"{100 * _value(table, r, 'captured_rate'):.1f}%",
            f"{100 * _value(table, r, 'truncated_rate'):.1f}%",
        ]
        rows.append(cells)
    return header, rows


def format_headline(table: pa.Table) -> str:
    """The headline table as aligned plain text (for the terminal)."""
    header, rows = headline_rows(table)
    widths = [max(len(x) for x in col) for col in zip(header, *rows, strict=True)]
    lines = [
        "  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)).rstrip()
        for line in (header, *rows)
    ]
    return "\n".join(lines)


def _plain(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict | list | tuple):
        return json.dumps(v, default=str)
    return str(v)


def _grid_text(values: list[float]) -> str:
    if not values:
        return "n/a"
    if len(values) > 3:
        step = np.diff(values)
        if np.allclose(step, step[0]):
            return f"{values[0]:g} to {values[-1]:g} step {step[0]:g} ({len(values)} values)"
    return ", ".join(f"{v:g}" for v in values)


# --- sections ---------------------------------------------------------------------------------


def _training_rows(mods: dict[str, Any]) -> list[list[str]]:
    """Training options of the run's modules, read from the modules file the manifest names
    when it is still there and has the run's checksum (else nothing: never a guess)."""
    from modarb.modules import load_modules

    path = mods.get("path")
    if not path or not Path(path).is_file():
        return []
    try:
        found = load_modules(path)
    except ValueError:
        return [["modules file", f"{path} no longer loads; training options unknown"]]
    if found.checksum != mods.get("checksum"):
        return [["modules file", f"{path} now holds other modules; training options unknown"]]
    imported = [h for h in found.history if h.get("imported")]
    if imported:
        h = imported[0]
        return [
            ["modules", f"imported from {h.get('repository')} at {h.get('commit')}, not trained"]
        ]
    rows = [["training options", _plain(found.config.to_dict())]]
    if found.train_seconds:
        rows.append(
            ["training seconds", _plain({k: round(v, 3) for k, v in found.train_seconds.items()})]
        )
    return rows


def _setup(run: Run, extra: dict[str, Any] | None) -> list:
    m = run.manifest
    cfg = m.get("config", {}) if isinstance(m.get("config"), dict) else {}
    po, pc = (sorted(float(x) for x in v) for v in run.grid())
    rows = [
        ["run folder", str(run.path)],
        ["status", _plain(m.get("status", "n/a"))],
        ["created", _plain(m.get("created", "n/a"))],
        ["arbitrators", ", ".join(run.arbitrators)],
        ["p_obstacle grid", _grid_text(po)],
        ["p_chase grid", _grid_text(pc)],
        ["maps per setting", _plain(cfg.get("maps", m.get("maps", "n/a")))],
        ["trials", str(run.trials.num_rows)],
    ]
    for key in ("size", "p_prize", "max_steps", "seed"):
        rows.append([key, _plain(run.setting(key, "n/a"))])
    arbs = m.get("arbitrators")
    if isinstance(arbs, dict):
        rows.append(["arbitrator options", _plain(arbs)])
    mods = m.get("modules")
    if isinstance(mods, dict):
        for k in ("checksum", "classes", "path", "size"):
            if k in mods:
                rows.append([f"modules {k}", _plain(mods[k])])
        rows += _training_rows(mods)
    elif "modules_checksum" in m:
        rows.append(["modules checksum", _plain(m["modules_checksum"])])
    for k, v in (extra or {}).items():
        rows.append([str(k), _plain(v)])
    blocks: list = [doc.Heading(2, "Setup"), doc.Table(["item", "value"], rows)]
    timings = m.get("timings")
    if isinstance(timings, dict) and timings:
        blocks += [
            doc.Heading(3, "Timings"),
            doc.Table(["timing", "value"], [[k, _plain(v)] for k, v in timings.items()]),
        ]
        attempts = m.get("attempts")
        if isinstance(attempts, list) and attempts:
            blocks.append(
                doc.Para(
                    f"The sweep ran in {len(attempts)} attempt(s): "
                    + "; ".join(
                        f"{a.get('status', '?')} after "
                        f"{_plain(a.get('seconds'))} s on "
                        f"{a.get('backend', '?')}"
                        for a in attempts
                        if isinstance(a, dict)
                    )
                    + "."
                )
            )
    return blocks


def _values(run: Run, summary: pa.Table) -> list:
    if "combination" not in run.arbitrators:
        return [
            doc.Heading(2, "The thesis's numbers beside ours"),
            doc.Para(
                "The thesis states its numbers for Module Combination, which this run does "
                "not include; add 'combination' to the sweep's arbitrators to compare them."
            ),
        ]
    checks = check_values(summary)
    rows = []
    for c in checks:
        s = c.spec
        thesis = f"{'at least ' if s.at_least else ''}{s.value:g}"
        thesis += "%" if is_percent(s.metric) else ""
        ours = (
            estimate(
                s.metric, c.ours / s.metric.scale, c.lo / s.metric.scale, c.hi / s.metric.scale
            )
            if c.in_grid
            else "not in grid"
        )
        rows.append(
            [
                f"{display_name(s.arbitrator)}: {s.text}",
                f"({s.p_obstacle:g}, {s.p_chase:g})",
                thesis,
                ours,
                str(c.n),
                c.verdict,
                c.note,
            ]
        )
    blocks: list = [
        doc.Heading(2, "The thesis's numbers beside ours"),
        doc.Para(
            "Chapter 3, section 3 states these results for Module Combination. 'ours' is our "
            "estimate with its 95% interval (Wilson for a rate, Student t for a mean); n "
            "counts the trials behind it (all trials, the successful ones, or the failed "
            "ones). An exact number agrees when it lies inside our interval; 'at least' "
            "agrees when our whole interval is at or above it. An estimate on fewer than "
            f"{MIN_N} trials is not judged: its verdict is 'too few'."
        ),
        doc.Table(
            ["result", "(p_obstacle, p_chase)", "thesis", "ours [95% CI]", "n", "verdict", "note"],
            rows,
        ),
    ]
    missing = [c for c in checks if not c.in_grid]
    if missing:
        blocks.append(
            doc.Para("Not in this run's grid: " + "; ".join(c.note for c in missing) + ".")
        )
    # The other reading of "at least 59.5%": no setting falls below it.
    if "combination" in run.arbitrators:
        arb = np.asarray(summary.column("arbitrator").to_pylist(), dtype=object)
        rows_c = np.nonzero(arb == "combination")[0]
        v = summary.column(PERC_COLLECTED_FAILED.mean_col).to_numpy(zero_copy_only=False)
        v = v[rows_c].astype(np.float64)
        if np.isfinite(v).any():
            k = int(rows_c[np.nanargmin(v)])
            blocks.append(
                doc.Para(
                    "Read as 'no setting falls below 59.5%', the lowest setting mean of prizes "
                    "collected in Module Combination's failed trials is "
                    f"{100.0 * _value(summary, k, PERC_COLLECTED_FAILED.mean_col):.1f}% at "
                    f"(p_obstacle {_value(summary, k, 'p_obstacle'):g}, p_chase "
                    f"{_value(summary, k, 'p_chase'):g})."
                )
            )
    return blocks


def has_published_section(run: Run) -> bool:
    """Whether ``run``'s report compares it with the published result tables of the
    original experiment: it was played under the original rules and holds Module Combination
    or Module Selection, the arbitrators with a published table. A thesis run or not (the
    thesis's title, numbers and claims stay for :func:`is_thesis_run`)."""
    from modarb.analysis.published import PUBLISHED

    return rules_of(run) == "original" and any(a in run.arbitrators for a in PUBLISHED)


def _published(run: Run, summary: pa.Table, out_dir: Path | None, draw: bool = True) -> list:
    """For a run of :func:`has_published_section`: the comparison with the published result
    tables (:mod:`modarb.analysis.published`); nothing for any other run."""
    if not has_published_section(run):
        return []
    from modarb.analysis.published_report import published_section
    from modarb.analysis.summary import summarize_by_difficulty

    base = run.path if out_dir is None else out_dir
    return published_section(summary, summarize_by_difficulty(run.trials), base, draw=draw)


def with_published_reward(trials: pa.Table) -> pa.Table:
    """``trials`` with ``cum_reward`` replaced by the run's stored ``cum_reward_published``
    (the published count, a capture ``-r_predator``); the same table for the same ``trials``
    (so that claims tested on it are tested once)."""

    def replace() -> pa.Table:
        i = trials.column_names.index("cum_reward")
        return trials.set_column(i, "cum_reward", trials.column("cum_reward_published"))

    return derived(trials, "published reward", replace)


def _one_seed_note(run: Run) -> str:
    """What the claims' verdicts rest on: the maps of the run's one sweep seed."""
    config = run.manifest.get("config")
    seed = config.get("seed") if isinstance(config, dict) else None
    which = f"its sweep seed {seed}" if isinstance(seed, int) else "its one sweep seed"
    return (
        f"These verdicts rest on the maps and predator moves this run drew from {which}, and a "
        "verdict can change with the seed: `modarb reproduce` states each claim per sweep "
        "seed and on all of them together (claims_over_seeds.md in its folder)."
    )


def _claims(run: Run) -> list:
    claims = check_claims(run.trials)
    region, how = corner_region(settings_of(run.trials))
    blocks: list = [
        doc.Heading(2, "The thesis's claims, tested"),
        doc.Para(
            "Every arbitrator played the same maps (same seeds) in each setting, so each "
            "comparison is paired map by map: McNemar's exact test for success, the "
            "Wilcoxon signed-rank test for cumulative reward, steps and prizes collected "
            "(steps on the maps both arbitrators solved, prizes on the maps both failed). "
            "'Most settings' is tested with a binomial test of the number of settings where "
            "the arbitrator is best, against half. Tests are two-sided at alpha "
            f"{ALPHA:g}. "
            + band_description(run.trials)
            + f" Claim (c)'s region: {how} ({len(region)} settings). "
            + _one_seed_note(run)
        ),
        doc.Table(["claim", "verdict"], [[f"({c.key}) {c.title}", c.verdict] for c in claims]),
    ]
    for c in claims:
        blocks += [
            doc.Heading(3, f"({c.key}) {c.title}: {c.verdict}"),
            doc.Para(f'Thesis: "{c.thesis}"'),
            doc.Table(
                ["statement", "our numbers", "test", "verdict"],
                [
                    [
                        p.statement + ("" if p.primary else " (context, not in the verdict)"),
                        p.evidence,
                        p.test,
                        p.verdict,
                    ]
                    for p in c.parts
                ],
            ),
        ]
        for p in c.parts:
            if p.rows:
                blocks.append(doc.Table(p.rows[0], p.rows[1:]))
        parts = ""
        if len([p for p in c.parts if p.primary]) > 1:
            parts = (
                " By part: "
                + "; ".join(f"{p.statement}: {p.verdict}" for p in c.parts if p.primary)
                + "."
            )
        untestable = all(p.test == "none" for p in c.parts)
        sentence = (
            "Not testable on this run: it lacks the arbitrators the claim is about."
            if untestable
            else _verdict_sentence(c.verdict)
        )
        blocks += [
            doc.Para(f"Verdict: {c.verdict}. " + sentence + parts),
            doc.Para("What could explain a difference: " + c.explanation),
        ]
    return blocks


def _axis_note(run: Run) -> list:
    if rules_of(run) != "original":
        return []
    return [
        doc.Heading(2, "Rules and axis"),
        doc.Para(
            "This run plays the original rules (docs/domain.md): the rules of the code that "
            "produced the thesis's result tables. Its p_chase column is the chase "
            "probability the original loop ran, 0 .. 0.5; the thesis's text and figures "
            "label it 0.5 .. 1.0 (+0.5). The thesis's numbers and claims below are read on "
            "the thesis's axis; the comparison with the published tables on the chase "
            "probability."
        ),
    ]


def _published_reward_claim(run: Run) -> list:
    """Claim (a) again with cum_reward counted as the published tables count it."""
    if rules_of(run) != "original":
        return []
    claims = [c for c in check_claims(with_published_reward(run.trials)) if c.key == "a"]
    if not claims:
        return []
    c = claims[0]
    return [
        doc.Heading(3, f"(a) with cum_reward as published: {c.verdict}"),
        doc.Para(
            "The published tables count a capture +100 instead of -100 (main.py: "
            "'cumReward -= R_PREDATOR'); claim (a) tested again on that count: "
            + "; ".join(f"{p.statement}: {p.evidence} ({p.verdict})" for p in c.parts if p.primary)
            + "."
        ),
    ]


def _verdict_sentence(verdict: str) -> str:
    return {
        "agree": "Our data support the thesis's claim.",
        "differ": "Our data contradict the thesis's claim.",
        "inconclusive": "Our data neither support nor contradict the claim at this sample size.",
    }[verdict]


def _figures(
    run: Run,
    out_dir: Path | None = None,
    redraw: bool = False,
    style: str = "heatmap",
    draw: bool = True,
    reference: str | None = None,
) -> list:
    base = run.path if out_dir is None else out_dir
    out = base / "figures"
    ref = check_reference(run, reference)
    expected = [s for s in FIGURES if s is not FIG5 or "combination" in run.arbitrators]
    missing = not all((out / f"{s.stem}.png").is_file() for s in expected)
    if draw and (redraw or missing):
        draw_run(run, base, style=style, reference=ref)
    blocks: list = [doc.Heading(2, "Figures")]
    for s in expected:
        caption = f"{s.thesis} (ours): {s.caption_for(style, ref)}"
        blocks.append(doc.Image(out / f"{s.stem}.png", caption))
    return blocks


def _rank(order: Sequence[str]):
    """A sort key that puts names in ``order`` (others after, in their own order)."""
    index = {a: i for i, a in enumerate(order)}
    return lambda a: index.get(a, len(index))


def _estimate_cells(e, inner) -> list[str]:
    from modarb.analysis.aggregate import format_estimate

    cells = [f"{100 * e.value:.1f}%", format_estimate(e).split(" ", 1)[1]]
    if inner is not None:
        cells.append(format_estimate(inner).split(" ", 1)[1])
    return cells


def _check_distinct_modules(runs: Sequence[Run]) -> None:
    """Fail unless every run played modules of its own (``seed_runs`` stand for other
    training seeds, so two runs of one modules file would count one seed twice)."""
    seen: dict[str, Path] = {}
    for r in runs:
        checksum = (r.manifest.get("modules") or {}).get("checksum")
        if checksum is None:
            continue
        if checksum in seen:
            raise ValueError(
                f"seed_runs: {r.path} played the same modules as {seen[checksum]} (checksum "
                f"{checksum[:12]}); each seed run needs modules of another training seed"
            )
        seen[checksum] = r.path


def check_seed_runs(run: Run, seed_runs: Sequence[str | os.PathLike[str]]) -> list[Run]:
    """The seed runs of ``run`` loaded and checked (each a finished run of the same grid and
    arbitrators, with modules of its own), so that a caller can refuse them before it writes
    anything; ``ValueError`` names what is wrong."""
    from modarb.analysis.aggregate import success_scores

    others = [load_run(p) for p in seed_runs]
    _check_distinct_modules([run, *others])
    if others:
        success_scores([r.trials for r in (run, *others)], arbitrators=run.arbitrators)
    return others


def aggregate_section(
    run: Run,
    seed_runs: Sequence[Run] = (),
    out_dir: Path | None = None,
    seed: int = 0,
    draw: bool = True,
) -> list:
    """The report's "Aggregate statistics" blocks (:mod:`modarb.analysis.aggregate`): the
    mean, median and IQM of each arbitrator's success rate over the settings, the
    probability of improvement of every pair, and the performance-profile figure, with
    bootstrap intervals over the settings and, with ``seed_runs`` (the same sweep with
    modules of other training seeds), over training seeds too. Writes
    ``figures/aggregates.png`` and ``aggregates.csv`` under ``out_dir`` (default: the run
    folder; the figure only with ``draw``)."""
    import pyarrow.csv as pacsv

    from modarb.analysis.aggregate import (
        AGGREGATES_STEM,
        aggregate,
        figure_aggregates,
        success_scores,
    )

    base = run.path if out_dir is None else out_dir
    runs = [run, *seed_runs]
    scores = success_scores([r.trials for r in runs], arbitrators=run.arbitrators)
    several = len(runs) > 1
    agg = aggregate(scores.values, over="settings+seeds", seed=seed)
    inner = aggregate(scores.values, over="seeds", seed=seed) if several else None
    table = agg.table()
    if inner is not None:
        t = inner.table()
        table = table.append_column("seeds_lo", t.column("lo")).append_column(
            "seeds_hi", t.column("hi")
        )
    atomic_write(base / "aggregates.csv", lambda fh: pacsv.write_csv(table, fh))
    path = base / "figures" / f"{AGGREGATES_STEM}.png"
    if draw:
        figure_aggregates(agg, path, seeds_only=inner)
    level = f"{100 * agg.confidence:g}%"
    over = "settings and training seeds" if several else "settings"
    header = ["arbitrator", "statistic", "estimate", f"{level} CI over {over}"]
    if several:
        header.append(f"{level} CI over training seeds")
    rows = []
    for a in sorted(agg.arbitrators, key=_rank(run.arbitrators)):
        for name, d, i in (
            ("mean", agg.mean, inner.mean if inner else None),
            ("median", agg.median, inner.median if inner else None),
            ("IQM", agg.iqm, inner.iqm if inner else None),
        ):
            rows.append([display_name(a), name, *_estimate_cells(d[a], i[a] if i else None)])
    poi_header = ["pair", "P(a > b)", f"{level} CI over {over}"]
    if several:
        poi_header.append(f"{level} CI over training seeds")
    poi_rows = []
    for (a, b), e in agg.improvement.items():
        cells = [f"{e.value:.2f}", f"[{e.lo:.2f}, {e.hi:.2f}]"]
        if inner is not None:
            i = inner.improvement[(a, b)]
            cells.append(f"[{i.lo:.2f}, {i.hi:.2f}]")
        poi_rows.append([f"P({display_name(a)} > {display_name(b)})", *cells])
    seeds_text = (
        f"{len(runs)} training seeds (one run each, the modules trained with that seed; the "
        "first is this report's run)"
        if several
        else "one training seed (this run)"
    )
    return [
        doc.Heading(2, "Aggregate statistics"),
        doc.Para(
            "Each setting's success rate is one score (a fraction, shown in percent); the "
            f"aggregates of Agarwal et al. 2021 run over the {agg.n_settings} settings and "
            f"{seeds_text}. The median is over the settings' mean scores; the interquartile "
            "mean (IQM) is the mean of the middle 50% of every score pooled, robust to a few "
            "extreme settings; P(a > b) is the chance that a run of a beats a run of b in a "
            "setting drawn at random (ties count one half; with one seed: the share of "
            "settings a wins); the performance profile gives the fraction of settings with "
            f"success at or above each threshold. Intervals: {level} percentile intervals of "
            f"{agg.reps} bootstrap replicates (seed {agg.seed}) drawn over the {over}"
            + (
                "; the last column resamples the training seeds within each setting only, "
                "the stratified bootstrap of Agarwal et al. (the settings fixed)"
                if several
                else ""
            )
            + ". No interval here includes the map-to-map noise inside a setting (the "
            "per-setting Wilson intervals do): an interval over settings says how much the "
            "aggregate depends on which settings the grid holds. Numbers also in "
            "aggregates.csv (fractions)."
        ),
        doc.Table(header, rows),
        doc.Table(poi_header, poi_rows),
        doc.Image(
            path,
            "Aggregate success: median and IQM with their intervals (left), performance "
            "profiles with pointwise bands (middle), probability of improvement of each pair "
            "(right)" + ("; thin bars: over training seeds only." if several else "."),
        ),
    ]


def differences_section(run: Run, reference: str) -> list:
    """Every other arbitrator against ``reference``, metric by metric, paired map by map:
    the pooled difference over every setting with its paired test, and how many settings
    favour each side significantly at :data:`~modarb.analysis.compare.ALPHA`, uncorrected
    and after Holm's correction over the settings (the marks of Figures 7-10)."""
    po, pc = run.grid()
    ref_name = display_name(reference)
    rows = []
    for arb in (a for a in run.arbitrators if a != reference):
        for metric in (SUCCESS, CUM_REWARD, STEPS_SUCCESS, PERC_COLLECTED_FAILED):
            try:
                pooled = pooled_test(run.trials, metric, arb, reference)
                grid = difference_grid(run.trials, metric, arb, po, pc, reference)
            except ValueError as exc:  # not paired (other maps): no test
                rows.append([display_name(arb), metric.short, "n/a", "", "", str(exc), ""])
                continue
            sign = 1.0 if metric.higher_is_better else -1.0
            better = np.nan_to_num(grid.diff * sign, nan=0.0) > 0
            worse = np.nan_to_num(grid.diff * sign, nan=0.0) < 0
            unit = "" if not is_percent(metric) else " pts"
            diff = (
                f"{pooled.diff * metric.scale:+.2f}{unit} "
                f"[{pooled.diff_lo * metric.scale:+.2f}, {pooled.diff_hi * metric.scale:+.2f}]"
                if pooled.n and math.isfinite(pooled.diff)
                else "n/a"
            )
            rows.append(
                [
                    display_name(arb),
                    metric.short,
                    diff,
                    str(pooled.n),
                    f"{pooled.p_value:.3g}" if math.isfinite(pooled.p_value) else "n/a",
                    f"{int((grid.significant & better).sum())} / "
                    f"{int((grid.significant & worse).sum())} of "
                    f"{int(np.isfinite(grid.p_value).sum())}",
                    f"{int((grid.significant_holm & better).sum())} / "
                    f"{int((grid.significant_holm & worse).sum())}",
                ]
            )
    if not rows:
        return []
    return [
        doc.Heading(2, f"Paired differences against {ref_name}"),
        doc.Para(
            f"Each arbitrator minus {ref_name} on the maps both played (same seeds): the "
            "difference pooled over every setting with its 95% interval and paired test "
            "(McNemar's exact test for success, Wilcoxon's signed-rank test otherwise; steps "
            "on the maps both solved, prizes collected on the maps both failed), then the "
            f"settings where the per-setting test is significant at {ALPHA:g} in favour of the "
            f"arbitrator / of {ref_name}, uncorrected and after Holm's correction over the "
            "settings. Rates in percentage points (pts). Figures 7-10 map the same "
            "differences setting by setting."
        ),
        doc.Table(
            [
                "arbitrator",
                "metric",
                f"difference from {ref_name} [95% CI]",
                "pairs",
                "p (pooled)",
                "settings better / worse at 5%",
                "after Holm",
            ],
            rows,
        ),
    ]


def _method() -> list:
    return [
        doc.Heading(2, "Method"),
        doc.Para(
            "Intervals are 95%: Wilson score intervals for rates, Student t intervals for means, "
            "shown clipped to the possible range (steps >= 0, percentages within 0-100; the "
            "summary files keep the raw t intervals). Pooled rows treat every trial of the pooled "
            "settings alike; every setting has the same number of maps, so a pooled mean is the "
            "mean of the setting means; the aggregate statistics treat each setting as one "
            "score instead (their section says how). Per-setting "
            "significance counts are not corrected for multiple testing; they describe, and the "
            "verdicts rest on one binomial or pooled test per statement. Figures and numbers are "
            "computed from trials.parquet only. docs/reproduce.md describes every step."
        ),
    ]


def _int(n: Any) -> str:
    return f"{int(n):,}" if isinstance(n, int | float) and math.isfinite(n) else "n/a"


def _secs(x: Any) -> str:
    return f"{float(x):.2f}" if isinstance(x, int | float) and math.isfinite(x) else "n/a"


def cost_rows(joint: Joint, cost: dict[str, Any] | None) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the cost table: each agent's training wall time and env steps
    beside its success rate and cum_reward on the sweep's maps (all settings pooled)."""
    table = headline(joint.combined.trials)
    at = {table.column("arbitrator")[r].as_py(): r for r in range(table.num_rows)}
    header = [
        "agent",
        "what is trained",
        "train wall time (s)",
        "env steps to train",
        "success rate [95% CI]",
        "cum_reward [95% CI]",
        "trials",
    ]

    def results(name: str) -> list[str]:
        r = at[name]
        return [
            estimate(
                m,
                _value(table, r, m.mean_col),
                _value(table, r, m.lo_col),
                _value(table, r, m.hi_col),
            )
            for m in (SUCCESS, CUM_REWARD)
        ] + [str(table.column("n")[r].as_py())]

    rows = []
    ok = cost is not None and "why" not in cost
    classes = ", ".join(cost["classes"]) if ok and cost else "the modules"
    for k, arb in enumerate(joint.sweep.arbitrators):
        if k == 0:
            what = f"{len(cost['classes']) if ok and cost else 3} module classes ({classes}), "
            what += "SARSA(lambda), shared by every arbitrator"
            secs = _secs(cost["total_seconds"]) if ok and cost else "n/a"
            steps = _int(cost["total_steps"]) + " (training-world steps)" if ok and cost else "n/a"
        else:
            what, secs, steps = "the same modules", "(shared)", "(shared)"
        rows.append([display_name(arb), what, secs, steps, *results(arb)])
    for b in joint.baselines:
        cfg = b.manifest.get("config", {})
        tr = b.manifest.get("training", {})
        what = (
            f"{str(cfg.get('algo', '?')).upper()} MLP {cfg.get('hidden')}, "
            f"{b.manifest.get('policy', {}).get('parameters', '?')} parameters"
        )
        rows.append(
            [
                display_name(b.name),
                what,
                _secs(tr.get("seconds")),
                _int(tr.get("env_steps")),
                *results(b.name),
            ]
        )
    return header, rows


def _baselines_section(joint: Joint, cost: dict[str, Any] | None) -> list:
    header, rows = cost_rows(joint, cost)
    blocks: list = [
        doc.Heading(2, "Deep RL baselines and what each agent costs"),
        doc.Para(
            "What a user who does not know modular RL would train instead: one network on the "
            "whole grid world (Stable-Baselines3; docs/baselines.md gives the observation "
            "encoding, network and tuning budget). Each baseline trained on the thesis's task "
            "distribution (a random map per episode, p_obstacle and p_chase drawn from the "
            "training grids) and then played exactly the maps and seeds of this sweep, so its "
            "rows sit beside the arbitrators' in the headline, the summary and Figures 7-10. "
            "The claims above are tested on the arbitrators only."
        ),
        doc.Table(header, rows),
    ]
    notes = []
    if cost is not None and "why" in cost:
        notes.append(f"Module training cost unknown: {cost['why']}.")
    elif cost is not None:
        notes.append(
            "Module training steps are steps of each class's two-object training world "
            "(agent and one object), counted by replaying the recorded training and checked "
            "bit for bit against the stored Q tables; its wall time is the replay's, with "
            "the compiled trainer warm (as recorded at training, including any compiling: "
            f"{_plain(cost.get('stored_seconds'))} s)."
        )
    for b in joint.baselines:
        cfg = b.manifest.get("config", {})
        tr = b.manifest.get("training", {})
        ev = b.manifest.get("eval", {})
        notes.append(
            f"{display_name(b.name)}: {cfg.get('algo')} trained for {_int(tr.get('env_steps'))} "
            f"env steps ({_int(tr.get('episodes'))} episodes capped at "
            f"{(cfg.get('world') or {}).get('max_steps', cfg.get('train_max_steps'))} steps, "
            f"{cfg.get('n_envs')} envs, "
            f"{tr.get('threads', 1)} CPU thread) in {_secs(tr.get('seconds'))} s; evaluated "
            f"with the {ev.get('policy')} policy on {_int(ev.get('trials'))} trials in "
            f"{_secs(ev.get('seconds'))} s; hyperparameters "
            f"{_plain(b.manifest.get('hyperparameters'))}."
        )
    blocks += [doc.Para(n) for n in notes]
    return blocks


def build_report(
    run: Run,
    extra: dict[str, Any] | None = None,
    joint: Joint | None = None,
    cost: dict[str, Any] | None = None,
    out_dir: Path | None = None,
    redraw: bool = True,
    style: str = "heatmap",
    seed_runs: Sequence[Run] = (),
    draw: bool = True,
    reference: str | None = None,
) -> list:
    """The report's blocks (headings, paragraphs, tables, images) for ``run``, in its
    arbitrators' order, each compared with ``reference`` (default: Module Combination, else
    the run's first arbitrator); the thesis's numbers and claims only for a thesis run
    (:func:`is_thesis_run`). User arbitrators that are not registered here are named as the
    run recorded them. With
    ``joint`` (the run and baselines evaluated on its maps) the baselines join the headline
    and the figures, and a cost table (``cost``: :func:`~modarb.analysis.joint.module_cost`)
    is added. Figures go to ``out_dir/figures`` (default: the run folder's), drawn in
    ``style`` (:data:`~modarb.analysis.figures.STYLES`); with ``joint`` they are redrawn
    unless ``redraw`` is False (the caller just drew them). ``seed_runs`` (the same sweep
    with modules of other training seeds) join the aggregate statistics. With ``draw``
    False no figure is drawn: the blocks link the files already in ``figures/``."""
    with shown_as(run):
        return _blocks(run, extra, joint, cost, out_dir, redraw, style, seed_runs, draw, reference)


def report_title(run: Run) -> str:
    """The report's title: :data:`TITLE` for a thesis run, else the comparison's."""
    return TITLE if is_thesis_run(run) else f"{COMPARISON_TITLE}: {run.path.name}"


def _blocks(
    run: Run,
    extra: dict[str, Any] | None,
    joint: Joint | None,
    cost: dict[str, Any] | None,
    out_dir: Path | None,
    redraw: bool,
    style: str,
    seed_runs: Sequence[Run],
    draw: bool,
    reference: str | None,
) -> list:
    shown = run if joint is None else joint.combined
    ref = check_reference(run, reference)
    summary = summarize(run.trials)
    thesis = is_thesis_run(run)
    header, rows = headline_rows(headline(shown.trials), shown.arbitrators)
    names = ", ".join(display_name(a) for a in shown.arbitrators)
    intro = f"Run folder {run.path.name}: {shown.trials.num_rows} trials of {names}. "
    if thesis:
        thesis_settings = ", ".join(
            sorted({f"({v.p_obstacle:g}, {v.p_chase:g})" for v in THESIS_VALUES})
        )
        intro += f"The thesis's stated numbers are at (p_obstacle, p_chase) = {thesis_settings}."
    else:
        intro += (
            f"Each arbitrator is compared with {display_name(ref)}. Not a run of the thesis's "
            "experiment (its three arbitrators at a setting it quotes, with modules of its "
            "three classes), so no number or claim of the thesis is tested here."
        )
        if has_published_section(run):
            from modarb.analysis.published import PUBLISHED

            compared = " and ".join(display_name(a) for a in PUBLISHED if a in run.arbitrators)
            intro += (
                f" It was played under the original rules: {compared} "
                f"{'are' if ' and ' in compared else 'is'} compared with the published tables "
                "of the original experiment."
            )
    thesis_blocks: list = []
    if thesis:
        thesis_run = on_thesis_axis(run)
        thesis_summary = summary if thesis_run is run else summarize(thesis_run.trials)
        thesis_blocks = [
            *_axis_note(run),
            *_values(thesis_run, thesis_summary),
            *_published(run, summary, out_dir, draw),
            *_claims(thesis_run),
            *_published_reward_claim(thesis_run),
        ]
    return [
        doc.Heading(1, report_title(run)),
        doc.Para(intro),
        *_setup(run, extra),
        doc.Heading(2, "Headline"),
        doc.Para(
            "Every setting of the run pooled, per arbitrator, in the sweep's order; 95% "
            "intervals in brackets. Steps count successful trials only, prizes collected "
            "failed trials only."
        ),
        doc.Table(header, rows),
        *differences_section(run, ref),
        *(thesis_blocks if thesis else _published(run, summary, out_dir, draw)),
        *(_baselines_section(joint, cost) if joint is not None else []),
        *aggregate_section(run, seed_runs, out_dir, draw=draw),
        *_figures(
            shown,
            out_dir,
            redraw=joint is not None and redraw,
            style=style,
            draw=draw,
            reference=ref,
        ),
        *_method(),
    ]


def write_report(
    run_dir: str | os.PathLike[str],
    extra: dict[str, Any] | None = None,
    baselines: Sequence[str | os.PathLike[str]] = (),
    out_dir: str | os.PathLike[str] | None = None,
    redraw: bool = True,
    style: str = "heatmap",
    seed_runs: Sequence[str | os.PathLike[str]] = (),
    draw: bool = True,
    reference: str | None = None,
    cost: dict[str, Any] | None = None,
) -> Path:
    """Write ``report.md`` and ``report.html`` into ``out_dir`` (default ``run_dir``);
    returns the Markdown path. Every arbitrator is compared with ``reference`` (one of the
    run's; default Module Combination, else the run's first), in the headline's order of
    the sweep's arbitrators; a thesis run (:func:`is_thesis_run`) also gets the thesis's
    numbers and claims.

    Figures are drawn in ``style`` ('heatmap' or '3d'). ``seed_runs`` are run folders of
    the same sweep played with modules of other training seeds: their success rates join
    the run's in the "Aggregate statistics" section (every folder must hold the run's
    arbitrators on its settings).

    ``extra`` holds facts the run folder does not know (e.g. module training time and
    options), printed in the Setup section. ``baselines`` are baseline run folders
    (``modarb baseline``) evaluated on the run's maps: they join the headline and Figures
    7-10, the report gains a cost table, and ``cost`` (the module training cost, measured by
    the caller, :func:`modarb.studies.cost.module_cost`: analysis never retrains; None: not
    measured) is written beside it as ``cost.json``. Figures missing from ``figures/`` are
    drawn first (all of them, with baselines, unless ``redraw`` is False). With ``draw``
    False no figure is drawn at all: the report links the ones in ``figures/``, which the
    caller knows are up to date (e.g. only ``extra`` changed). Raises ``ValueError`` for a
    missing or malformed run or baseline.
    """
    if extra is not None and not isinstance(extra, dict):
        raise ValueError(f"extra must be a dict of facts to print, got {type(extra).__name__}")
    check_style(style)
    run = load_run(run_dir)
    check_reference(run, reference)
    others = check_seed_runs(run, seed_runs)
    out = run.path if out_dir is None else Path(out_dir)
    joint = None
    if baselines:
        from modarb.analysis.joint import join_baselines

        joint = join_baselines(run, list(baselines))
        cost = cost if cost is not None else {"why": "the caller did not measure it"}
        text = json.dumps(cost, indent=2) + "\n"
        atomic_write(out / "cost.json", lambda fh: fh.write(text.encode()))
    blocks = build_report(run, extra, joint, cost, out, redraw, style, others, draw, reference)
    return doc.write(out, blocks, report_title(run))[0]
