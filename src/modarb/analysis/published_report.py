"""The report's section on a run beside the thesis's published result tables: the counts
table, one per-setting table per arbitrator with a published table, and the figures of
:mod:`modarb.analysis.published_figures`, as blocks of :mod:`modarb.analysis.document`."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import pyarrow as pa

from modarb.analysis import document as doc
from modarb.analysis.metrics import PERC_COLLECTED_FAILED, STEPS_SUCCESS
from modarb.analysis.plotstyle import display_name
from modarb.analysis.published import (
    ALPHA,
    PUBLISHED,
    PublishedComparison,
    compare_published,
)
from modarb.analysis.published_figures import (
    SHOWN,
    draw_published,
    published_figure_paths,
)
from modarb.analysis.text import estimate
from modarb.reference import ORIGINAL_COMMIT, ORIGINAL_REPOSITORY


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100.0 * x:.1f}%"


def _steps(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.2f}"


def _p(x: float) -> str:
    return f"{x:.3g}" if x >= 0.001 else f"{x:.1e}"


def counts_rows(comparisons: Sequence[PublishedComparison]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the counts table: per arbitrator, the settings compared and how
    many differ at 5 % and after Holm."""

    header = [
        "arbitrator",
        "settings compared",
        "maps per setting (ours / published)",
        "differ at 5%",
        "differ after Holm",
        "expected by chance at 5%",
        "published steps inside our 95% CI",
        "published collected inside our 95% CI",
        "success, settings pooled (ours / published)",
    ]
    rows = []
    for c in comparisons:
        t = c.table
        ours_n = sorted({int(v) for v in t.column("n").to_pylist()})
        pub_n = sorted({int(v) for v in t.column("published_n").to_pylist()})
        inside = []
        for name in ("steps_inside", "collected_inside"):
            v = [x for x in t.column(name).to_pylist() if x is not None]
            inside.append(f"{sum(v)} of {len(v)}")
        k1, n1 = sum(t.column("n_success").to_pylist()), sum(t.column("n").to_pylist())
        k2, n2 = (
            sum(t.column("published_successes").to_pylist()),
            sum(t.column("published_n").to_pylist()),
        )
        compared = f"{c.n_settings} of {c.n_published}"
        rows.append(
            [
                display_name(c.arbitrator),
                compared,
                f"{'/'.join(map(str, ours_n))} / {'/'.join(map(str, pub_n))}",
                str(c.n_differ),
                str(c.n_differ_holm),
                f"{c.expected_by_chance:.1f}",
                *inside,
                f"{_pct(k1 / n1)} / {_pct(k2 / n2)}",
            ]
        )
    return header, rows


def setting_rows(comparison: PublishedComparison) -> tuple[list[str], list[list[str]]]:
    """Header and rows of one arbitrator's per-setting table."""

    header = [
        "p_obstacle",
        "p_chase (thesis)",
        "chase prob.",
        "ours: successes",
        "published: successes",
        "ours - published",
        "Fisher p",
        "Holm p",
        "differs",
        "ours: steps [95% CI]",
        "published steps",
        "ours: collected [95% CI]",
        "published collected",
    ]
    rows = []
    for r in comparison.table.to_pylist():

        def f(name: str, row: dict = r) -> float:
            v = row[name]
            return math.nan if v is None else float(v)

        differs = "yes, after Holm" if r["differs_holm"] else "yes, at 5%" if r["differs"] else ""
        rows.append(
            [
                f"{r['p_obstacle']:g}",
                f"{r['p_chase_thesis']:g}",
                f"{r['p_chase']:g}",
                f"{r['n_success']}/{r['n']} ({_pct(f('success_rate'))})",
                f"{r['published_successes']}/{r['published_n']} "
                f"({_pct(f('published_success_rate'))})",
                f"{100.0 * f('difference'):+.1f} pp",
                _p(f("p_value")),
                _p(f("p_holm")),
                differs,
                estimate(STEPS_SUCCESS, f("steps_mean"), f("steps_lo"), f("steps_hi")),
                _steps(f("published_steps")),
                estimate(
                    PERC_COLLECTED_FAILED, f("collected_mean"), f("collected_lo"), f("collected_hi")
                ),
                _pct(f("published_collected")),
            ]
        )
    return header, rows


def published_section(
    summary: pa.Table,
    by_difficulty: pa.Table,
    out_dir: str | os.PathLike[str],
    title: str = "Beside the published tables of the original experiment",
    level: int = 2,
    alpha: float = ALPHA,
    draw: bool = True,
) -> list:
    """The report's blocks (:mod:`modarb.analysis.report`'s document model) comparing every
    arbitrator of ``summary`` that has a published table: an explanation, the counts table,
    the difference heatmap, one per-setting table per arbitrator and Figures 5 and 7-10
    beside the published values. Figures are written to ``out_dir/figures/`` (with ``draw``
    False they are not: the caller knows the ones there are up to date).
    ``by_difficulty`` is :func:`~modarb.analysis.summary.summarize_by_difficulty` of the run
    behind ``summary``."""

    blocks: list = [doc.Heading(level, title)]
    comparisons = []
    arbs = set(summary.column("arbitrator").to_pylist())
    for arb in (a for a in PUBLISHED if a in arbs):
        try:
            comparisons.append(compare_published(summary, arb, alpha=alpha))
        except ValueError as exc:  # e.g. a grid without a published setting: say so
            blocks.append(doc.Para(f"{display_name(arb)}: not compared: {exc}."))
    if not comparisons:
        if len(blocks) == 1:
            blocks.append(
                doc.Para(
                    "This run has neither Module Combination nor Module Selection, the two "
                    "arbitrators with a published table (Module Voting has none), so there "
                    "is nothing to compare."
                )
            )
        return blocks
    blocks.append(
        doc.Para(
            f"The experiment behind the thesis wrote its results per setting to "
            f"ModuleCombination (200 maps per setting) and ModuleSelection (300), kept in "
            f"{ORIGINAL_REPOSITORY} at commit {ORIGINAL_COMMIT[:12]} and packaged with modarb "
            "(ModuleVoting is a 5-trial test run: voting has no published table). Its p_chase "
            "was the predator's chase probability 0 ... 0.5, which the thesis labels 0.5 ... "
            "1.0 (chase probability + 0.5); the tables here use the thesis's label and name "
            "the chase probability beside it. Per setting, our success count is tested "
            "against the published count with Fisher's exact test on the 2 x 2 table "
            f"(two-sided; both numbers of maps known), at alpha {alpha:g} and after Holm's "
            "step-down correction over the settings of one arbitrator. If ours and the "
            "published were two runs of one experiment, about "
            f"{100 * alpha:g}% of the settings would differ at {alpha:g} by chance (Fisher's "
            "test is conservative: somewhat fewer) and none after Holm, in most runs. Steps "
            "and prizes collected are shown beside our 95% t intervals, not tested. The "
            "published steps_to_succeed holds 1000 where a setting had no success and "
            "collected_in_failures 1.0 where it had no failure: those sentinels are read as "
            "'n/a'."
        )
    )
    header, rows = counts_rows(comparisons)
    blocks.append(doc.Table(header, rows))
    missing = [c for c in comparisons if c.missing]
    for c in missing:
        blocks.append(
            doc.Para(
                f"{display_name(c.arbitrator)}: {len(c.missing)} published settings are not in "
                "this run's grid and are left out."
            )
        )
    fig_dir = Path(out_dir) / "figures"
    if draw:
        paths = draw_published(comparisons, by_difficulty, fig_dir)
    else:
        paths = published_figure_paths(comparisons, fig_dir)
    blocks.append(
        doc.Image(
            paths[0],
            "Ours minus the published success rate per setting (percentage points); a dot "
            "marks a setting that differs at 5%, a frame one that differs after Holm.",
        )
    )
    for c in comparisons:
        header, rows = setting_rows(c)
        blocks += [
            doc.Heading(level + 1, f"{display_name(c.arbitrator)}, setting by setting"),
            doc.Table(header, rows),
        ]
    blocks.append(doc.Heading(level + 1, "Figures beside the published values"))
    captions = [
        "Figure 5 beside the published table: Module Combination's success rate, steps to "
        "succeed and prizes collected in failed trials, ours (left) and published (right)."
    ] * (len(paths) - 5) + [
        f"{s.thesis} beside the published tables: {s.label}; (a) ours and published per "
        "arbitrator, (b) against task difficulty on the thesis's axis, ours with 95% bands, "
        "published dashed."
        for s in SHOWN.values()
    ]
    for path, caption in zip(paths[1:], captions, strict=True):
        blocks.append(doc.Image(path, caption))
    return blocks


def published_markdown(
    summary: pa.Table,
    by_difficulty: pa.Table,
    out_dir: str | os.PathLike[str],
    **options,
) -> str:
    """:func:`published_section` as Markdown (figures linked relative to ``out_dir``)."""

    blocks = published_section(summary, by_difficulty, out_dir, **options)
    return doc.to_markdown(blocks, Path(out_dir))


__all__ = ["counts_rows", "published_markdown", "published_section", "setting_rows"]
