"""The overview report of ``modarb reproduce`` links every run's report behind a thumbnail of
its Figure 8; pages show no literal Markdown marks."""

import re
import shutil
from html.parser import HTMLParser

from modarb.analysis.document import Gallery, Para, to_html, to_markdown
from modarb.analysis.overview import write_overview


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.images = [], []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "a":
            self.links.append(a["href"])
        elif tag == "img":
            self.images.append(a["src"])


def test_overview_links_each_run_report_behind_its_figure(tmp_path, report):
    # Both runs are copies of the report tests' run with its report (the overview reads only
    # what write_report wrote, so a second report would check nothing more).
    runs = {name: tmp_path / name / "run" for name in ("original", "standard")}
    for run in runs.values():
        shutil.copytree(report[0], run)
    md_path = write_overview(tmp_path, {}, [], [], {}, [], runs)
    page = md_path.with_suffix(".html").read_text()
    found = _Links()
    found.feed(page)
    assert found.links == ["original/run/report.html", "standard/run/report.html"]
    assert found.images == [f"{n}/run/figures/fig8_success.png" for n in runs]
    for target in found.links + found.images:
        assert (tmp_path / target).is_file(), target
    md = md_path.read_text()
    assert "[![original: success rate](original/run/figures/fig8_success.png)]" in md
    assert "(standard/run/report.md)" in md
    assert "`" not in page


def test_a_gallery_needs_the_page_folder_and_markdown_links_stay_markdown(tmp_path):
    blocks = [Para("see `x`"), Gallery([(tmp_path / "a.png", "A", tmp_path / "r" / "report.md")])]
    assert "<code>x</code>" in to_html(blocks, "t", tmp_path)
    assert re.search(r"\[!\[A\]\(a\.png\)\]\(r/report\.md\)", to_markdown(blocks, tmp_path))
    try:
        to_html(blocks, "t")
    except ValueError as exc:
        assert "base" in str(exc)
    else:
        raise AssertionError("a gallery without a base folder was accepted")
