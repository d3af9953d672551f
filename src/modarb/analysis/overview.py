"""The overview report of ``modarb reproduce``: the thesis as it was run against its
published tables, which of the original rules explain the gap to its text, greedy against
softmax voting, and the claims under both rule sets. It reads the records
:func:`modarb.studies.reproduce.reproduce` computed and links the runs' own reports."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from modarb.analysis import document as doc
from modarb.analysis.figures import METRIC_FIGURES
from modarb.analysis.metrics import SUCCESS
from modarb.analysis.report import headline_rows

FIG8_STEM = next(s.stem for s in METRIC_FIGURES if s.metric is SUCCESS)
"""The figure each run stands for in the overview (success rate, thesis Figure 8)."""

TITLE = "modarb reproduce: the thesis as it was run, and as its text reads"


def _pct(x: float) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.1f}%"


def _signed(x: float, unit: str = "") -> str:
    """``x`` with its sign, one decimal, and no '-0.0'."""
    return f"{0.0 if abs(x) < 0.05 else x:+.1f}{unit}"


def published_rows(published: list[dict[str, Any]]) -> list[list[str]]:
    return [
        [
            r["modules"],
            r["arbitrator"],
            str(r["settings"]),
            str(r["differ"]),
            str(r["differ_holm"]),
            f"{r['expected']:.1f}",
        ]
        for r in published
    ]


PUBLISHED_HEADER = [
    "modules",
    "arbitrator",
    "settings",
    "differ at 5%",
    "differ after Holm",
    "expected by chance",
]
ABLATION_HEADER = [
    "difference switched to the text",
    "arbitrator",
    "success (base)",
    "change in success [95% CI]",
    "change in cum_reward [95% CI]",
]


def ablation_rows(ablation: list[dict[str, Any]]) -> list[list[str]]:
    """Pooled over the ablation's settings: each variant's paired change per arbitrator."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in ablation:
        groups.setdefault((r["variant"], r["arbitrator"]), []).append(r)
    base = {arb: rows for (v, arb), rows in groups.items() if v == "original"}
    out = []
    for (variant, arb), rows in groups.items():
        if variant == "original":
            continue
        k = len(rows)
        ds = sum(r["d_success"] for r in rows) / k
        hs = math.sqrt(sum(r["d_success_half"] ** 2 for r in rows)) / k
        dr = sum(r["d_cum_reward"] for r in rows) / k
        hr = math.sqrt(sum(r["d_cum_reward_half"] ** 2 for r in rows)) / k
        b = sum(r["success"] for r in base[arb]) / len(base[arb])
        out.append(
            [
                f"{variant}: {rows[0]['change']}",
                arb,
                _pct(b),
                f"{_signed(100 * ds, ' pts')} [{_signed(100 * (ds - hs))}, "
                f"{_signed(100 * (ds + hs))}]",
                f"{_signed(dr)} [{_signed(dr - hr)}, {_signed(dr + hr)}]",
            ]
        )
    return out


def write_overview(
    out: Path,
    headlines: dict[str, Any],
    published: list[dict[str, Any]],
    ablation: list[dict[str, Any]],
    claims: dict[str, list[tuple[str, str, str]]],
    voting: list[dict[str, Any]],
    runs: dict[str, Path],
    over_seeds: dict[str, Any] | None = None,
) -> Path:
    """Write ``out/report.md`` and ``out/report.html``; returns the Markdown path.
    ``over_seeds``: the claims' verdicts over sweep seeds (``header`` and ``rows``, as
    :func:`modarb.studies.sweep_seeds.over_seeds_table` gives them), when there are several."""
    blocks: list = [
        doc.Heading(1, TITLE),
        doc.Para(
            "The thesis's result tables were produced by code whose rules differ from its "
            "text in several places (docs/domain.md lists each with its source). This report "
            "first replays the experiment as it was run, with the original Q tables, and "
            "compares it setting by setting with the published tables; then with modules "
            "trained by modarb under the original procedure; then switches each original "
            "rule back to the text's reading alone; and tests the thesis's claims under both "
            "rule sets. Each run's own report is linked below, with its Figure 8."
        ),
        doc.Heading(2, "The runs"),
        doc.Para(
            "Each run's report (its setup, headline, paired tests, claims and figures), "
            "behind its success-rate figure (Figure 8): "
            + ", ".join(f"{k}: {os.path.relpath(v / 'report.md', out)}" for k, v in runs.items())
            + "."
        ),
        doc.Gallery(
            [
                (v / "figures" / f"{FIG8_STEM}.png", f"{k}: success rate", v / "report.md")
                for k, v in runs.items()
            ]
        ),
    ]
    names = {
        "original": "The thesis as it was run (original rules, original Q tables)",
        "standard": "Today's rules as the text reads (modarb's training)",
    }
    for key, table in headlines.items():
        header, rows = headline_rows(table)
        blocks += [doc.Heading(2, names.get(key, key)), doc.Table(header, rows)]
    blocks += [
        doc.Heading(2, "Against the published tables"),
        doc.Para(
            "Per setting, Fisher's exact two-sided test of our success count against the "
            "published count (both n known); the number of settings that differ at 5%, and "
            "after Holm's correction over the settings. If both were the same experiment, "
            "about 5% of the settings differ by chance."
        ),
        doc.Table(PUBLISHED_HEADER, published_rows(published)),
    ]
    if ablation:
        settings = sorted({(r["p_obstacle"], r["p_chase_thesis"]) for r in ablation})
        blocks += [
            doc.Heading(2, "Which differences explain the gap"),
            doc.Para(
                "Base: the thesis as it was run (original rules, original tables). Each row "
                "switches one difference back to the text's reading and plays the same seeds "
                f"({ablation[0]['maps']} maps per setting) at the settings "
                + ", ".join(f"({a:g}, {b:g})" for a, b in settings)
                + " (p_chase on the thesis's axis); the change is the mean over those "
                "settings of the paired per-map difference. The row 'unedited Q3' keeps "
                "every original rule and plays the predator's table as it was before its "
                "hand edit, so it shows what the edit changes. Per setting: ablation.csv."
            ),
            doc.Table(ABLATION_HEADER, ablation_rows(ablation)),
        ]
    if voting:
        blocks += [
            doc.Heading(2, "Greedy or softmax voting"),
            doc.Para(
                "The voting run is not in the original repository; its config.py applies a "
                "softmax (tau 1) to the vote totals, the thesis says greedy did better. Both "
                "on the original run's maps, success by task band (thesis's axis):"
            ),
            doc.Table(
                ["band", "settings", "combination", "voting (greedy)", "voting (softmax)"],
                [
                    [
                        r["band"],
                        str(r["settings"]),
                        _pct(r["combination"]),
                        _pct(r["voting (greedy)"]),
                        _pct(r["voting (softmax)"]),
                    ]
                    for r in voting
                ],
            ),
        ]
    keys = sorted({k for rows in claims.values() for k, _, _ in rows})
    titles = {k: t for rows in claims.values() for k, t, _ in rows}
    verdicts = {name: {k: v for k, _, v in rows} for name, rows in claims.items()}
    blocks += [
        doc.Heading(2, "The thesis's claims under both rule sets"),
        doc.Para(
            "Verdicts of the paired tests of each run's report (p_chase on the thesis's axis). "
            "'original, published reward' tests the claims again with cum_reward counted as "
            "the published tables count it (a capture +100)."
        ),
        doc.Table(
            ["claim", *claims],
            [[f"({k}) {titles[k]}", *(verdicts[n].get(k, "-") for n in claims)] for k in keys],
        ),
    ]
    if over_seeds and over_seeds.get("rows"):
        header, rows = list(over_seeds["header"]), over_seeds["rows"]
        sensitive = [f"{r[0]} {r[1].split(')')[0]})" for r in rows if r[-1] == "yes"]
        blocks += [
            doc.Heading(2, "The claims over sweep seeds"),
            doc.Para(
                "The verdicts above rest on one sweep seed (its maps and predator moves). "
                "The original and standard sweeps were played again with further sweep seeds: "
                "'seed S' is a claim's verdict on that seed's trials alone, 'combined' on "
                "every seed's trials together (each pair of arbitrators kept within its seed, "
                "so the same paired tests run on all the maps), 'seed-sensitive' a claim "
                "whose verdict is not the same at every seed. "
                + (
                    "Seed-sensitive: " + ", ".join(sensitive) + "."
                    if sensitive
                    else "No verdict changes with the seed."
                )
                + " Also in claims_over_seeds.csv."
            ),
            doc.Table(header, [list(r) for r in rows]),
        ]
    return doc.write(out, blocks, TITLE)[0]
