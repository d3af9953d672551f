"""The Ray backend, on a local Ray instance the test starts, against the local backend."""

import dataclasses

import pytest

from modarb.experiments import load_manifest, load_trials, run_sweep

ray = pytest.importorskip("ray")

# Starting a local Ray instance alone takes several seconds: the whole file is a slow run.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def local_ray():
    if ray.is_initialized():
        pytest.skip("a Ray instance is already running in this process")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_gives_bit_for_bit_the_local_table(local_ray, tiny, modules9, tmp_path):
    local = load_trials(run_sweep(tiny, modules9, tmp_path / "local"))
    cfg = dataclasses.replace(tiny, backend="ray")
    out = run_sweep(cfg, modules9, tmp_path / "ray")
    assert load_trials(out).equals(local)
    m = load_manifest(out)
    assert m["attempts"][-1]["backend"] == "ray" and "ray" in m["versions"]
    # The driver's own Ray instance is left running for its owner.
    assert ray.is_initialized()


def test_ray_resumes_a_local_run_with_a_limit_in_flight(local_ray, tiny, modules9, tmp_path):
    out = run_sweep(tiny, modules9, tmp_path / "run")
    ref = load_trials(out)
    for name in ("combination-000", "voting-002", "selection-001"):
        (out / "chunks" / f"{name}.parquet").unlink()
    (out / "trials.parquet").unlink()
    run_sweep(dataclasses.replace(tiny, backend="ray", workers=1), modules9, out)
    assert load_trials(out).equals(ref)
    assert load_manifest(out)["attempts"][-1]["chunks_run"] == 3


def test_ray_workers_get_learned_w_and_history(local_ray, tiny, modules9, tmp_path):
    import numpy as np

    w = {n: np.linspace(0.0, 50.0, modules9.tables[n].shape[0]) for n in modules9.names}
    ms = modules9.evolve(learned_w=w, record={"kind": "w-learning", "episodes": 1})
    cfg = dataclasses.replace(tiny, arbitrators=("w-learning",))
    local = load_trials(run_sweep(cfg, ms, tmp_path / "local"))
    out = run_sweep(dataclasses.replace(cfg, backend="ray"), ms, tmp_path / "ray")
    assert load_trials(out).equals(local)
