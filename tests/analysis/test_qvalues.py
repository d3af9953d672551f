"""``modarb plot-qvalues``: each class's greedy action, weight and Q values, one row a class."""

from typer.testing import CliRunner

from modarb.analysis.plotstyle import DPI
from modarb.cli import app

from .helpers import png_size


def test_plot_qvalues_writes_one_row_of_panels_per_class(modules5, tmp_path):
    src = modules5.save(tmp_path / "m.npz")
    out = tmp_path / "figs" / "q.png"
    result = CliRunner().invoke(app, ["plot-qvalues", str(src), "--out", str(out)])
    assert result.exit_code == 0, result.output
    # 15 x 4.6 inches per class, at the one resolution every figure has
    assert png_size(out) == (15 * DPI, round(4.6 * len(modules5.classes) * DPI))
