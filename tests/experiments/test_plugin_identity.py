"""A plugin's code is part of a sweep's identity: a run never mixes two versions of it."""

import sys
from pathlib import Path

import pytest

from modarb.arbitration import ARBITRATORS, load_plugin, unregister
from modarb.experiments import SweepConfig, load_manifest, load_trials, run_sweep

NAME = "digest-probe"
SOURCE = """
from numba import njit
from modarb.arbitration import register
from modarb.domain.rng import argmax_random_tie

@njit
def decide(q, w, n, tau, rng, scores):
    for a in range(4):
        scores[a] = {sign}1.0 * q[0, a]
    return argmax_random_tie(scores, rng)

register({name!r}, decide, summary="the first instance's advice, or its opposite")
"""


def _write(path: Path, version: int) -> None:
    """Version 0 follows the first instance, version 1 does the opposite."""
    path.write_text(SOURCE.format(name=NAME, sign="-" if version else ""))


def _forget(path: Path) -> None:
    """Unregister the probe and drop its module, so that the file can be imported again."""
    if NAME in ARBITRATORS:
        unregister(NAME)
    for key, mod in list(sys.modules.items()):
        f = getattr(mod, "__file__", None)
        if f and Path(f).resolve() == path.resolve():
            del sys.modules[key]


@pytest.fixture
def probe(tmp_path):
    path = tmp_path / "probe_plugin.py"
    _write(path, 0)
    load_plugin(str(path))
    yield path
    _forget(path)


def _config(path: Path, **kw) -> SweepConfig:
    return SweepConfig(
        arbitrators=(NAME,),
        plugins=(str(path),),
        maps=2,
        p_obstacle="0,0.2",
        p_chase="0.5,1",
        world={"max_steps": 30},
        chunk_trials=2,
        seed=5,
        **kw,
    )


def _change(path: Path, version: int) -> None:
    """The same file, another decision, imported afresh (as a new process would)."""
    _forget(path)
    _write(path, version)
    load_plugin(str(path))


def test_the_manifest_records_each_plugin_file_and_digest(probe, modules5, tmp_path):
    import hashlib

    out = run_sweep(_config(probe), modules5, tmp_path / "run")
    data = probe.read_bytes()
    digest = hashlib.sha256(len(data).to_bytes(8, "little") + data).hexdigest()
    m = load_manifest(out)
    assert m["identity"]["plugin_sha256"] == {NAME: digest}
    entry = m["arbitrators"][NAME]
    assert entry["plugin_files"] == [str(probe.resolve())] and entry["plugin_sha256"] == digest


def test_a_run_of_built_ins_keeps_its_identity_without_plugin_fields(modules5, tmp_path):
    cfg = SweepConfig(arbitrators=("voting",), maps=2, p_obstacle="0", p_chase="1")
    out = run_sweep(cfg, modules5, tmp_path / "run")
    assert "plugin_sha256" not in load_manifest(out)["identity"]


@pytest.mark.slow
def test_a_changed_plugin_does_not_resume_an_interrupted_run(probe, modules5, tmp_path):
    """Stopped after two chunks, then the plugin file changes: the rerun is refused,
    naming the file, and the stored chunks of the first version stay as they were."""
    out = tmp_path / "run"

    def stop_after_two(p):
        if p.chunks_done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(_config(probe), modules5, out, progress=stop_after_two)
    stored = sorted(p.name for p in (out / "chunks").glob("*.parquet"))
    assert len(stored) == 2
    _change(probe, 1)
    with pytest.raises(ValueError) as refused:
        run_sweep(_config(probe), modules5, out)
    message = str(refused.value)
    assert f"code of arbitrator {NAME!r} in {probe.resolve()}" in message
    assert "holds a different sweep" in message
    assert sorted(p.name for p in (out / "chunks").glob("*.parquet")) == stored
    # Into a new folder the changed plugin runs, all its own.
    fresh = load_trials(run_sweep(_config(probe), modules5, tmp_path / "v2"))
    assert fresh.num_rows == 8


@pytest.mark.slow
def test_a_finished_run_is_not_reused_for_a_changed_plugin(probe, modules5, tmp_path):
    out = run_sweep(_config(probe), modules5, tmp_path / "run")
    before = (out / "trials.parquet").read_bytes()
    _change(probe, 1)
    with pytest.raises(ValueError, match=f"code of arbitrator '{NAME}' in "):
        run_sweep(_config(probe), modules5, out)
    assert (out / "trials.parquet").read_bytes() == before
    _change(probe, 0)  # the first version again: the run is its own, reused as it is
    assert run_sweep(_config(probe), modules5, out) == out


@pytest.mark.slow
def test_a_worker_whose_plugin_changed_since_the_driver_read_it_refuses_the_chunk(
    probe, modules5, tmp_path
):
    """The driver registered version 1; the file is version 2 by the time the worker
    processes import it: no chunk of version 2 is stored under the run's identity."""
    _write(probe, 1)  # the driver keeps version 1 imported
    out = tmp_path / "run"
    with pytest.raises(ValueError, match="is not the code the sweep started with"):
        run_sweep(_config(probe, workers=2), modules5, out)
    assert not list((out / "chunks").glob("*.parquet"))
