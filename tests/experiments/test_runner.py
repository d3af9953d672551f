"""The sweep runner: the stored table, the paired design, the manifest, resuming."""

import dataclasses
import json

import numpy as np
import pyarrow.compute as pc
import pytest

from modarb.domain import WorldConfig
from modarb.engine import run_trials
from modarb.experiments import (
    TRIAL_SCHEMA,
    SweepConfig,
    load_manifest,
    load_trials,
    plan_chunks,
    run_sweep,
    trial_seeds,
)
from modarb.experiments.backends import numba_threads_per_worker
from modarb.modules import train_modules
from modarb.schema import collected_fraction

COLUMNS = [
    "arbitrator",
    "p_obstacle",
    "p_chase",
    "map_index",
    "seed",
    "n_prizes",
    "n_obstacles",
    "success",
    "captured",
    "truncated",
    "steps",
    "cum_reward",
    "collected",
    "collected_fraction",
    "obstacle_hits",
    "cum_reward_published",
]


@pytest.fixture
def run(tiny, modules9, tmp_path):
    out = run_sweep(tiny, modules9, tmp_path / "run", modules_path="m.npz")
    return out, load_trials(out)


def test_table_has_exactly_the_documented_columns_and_types(run):
    _, t = run
    assert t.schema.names == COLUMNS
    assert t.schema.remove_metadata() == TRIAL_SCHEMA
    assert str(t.schema.field("arbitrator").type) == "string"
    assert [str(t.schema.field(c).type) for c in ("success", "captured", "truncated")] == [
        "bool"
    ] * 3


def test_rows_are_ordered_by_arbitrator_setting_and_map(run, tiny):
    _, t = run
    assert t.num_rows == tiny.n_trials == 72
    d = t.to_pydict()
    keys = list(zip(d["arbitrator"], d["p_obstacle"], d["p_chase"], d["map_index"], strict=True))
    expected = [
        (a, po, pc, m)
        for a in tiny.arbitrators
        for po in tiny.p_obstacle
        for pc in tiny.p_chase
        for m in range(tiny.maps)
    ]
    assert keys == expected


def test_design_is_paired_every_arbitrator_meets_the_same_maps(run, tiny):
    _, t = run
    seeds = trial_seeds(tiny.seed, 3, 2, 4).reshape(-1)
    per_arb = {}
    for a in tiny.arbitrators:
        rows = t.filter(pc.equal(t["arbitrator"], a))
        per_arb[a] = rows
        np.testing.assert_array_equal(rows["seed"].to_numpy(), seeds)
    ref = per_arb["combination"]
    for a in ("selection", "voting"):
        # Same seed and setting => same map: prize and obstacle counts agree everywhere.
        for col in ("n_prizes", "n_obstacles"):
            np.testing.assert_array_equal(per_arb[a][col].to_numpy(), ref[col].to_numpy())
    # The arbitrators do differ (otherwise this test would prove little).
    assert not np.array_equal(per_arb["selection"]["steps"].to_numpy(), ref["steps"].to_numpy())


def test_every_row_is_the_engine_trial_of_its_seed_and_setting(run, modules9, tiny):
    _, t = run
    d = t.to_pydict()
    world = WorldConfig(
        size=tiny.world.size, p_prize=tiny.world.p_prize, max_steps=tiny.world.max_steps
    )
    for a in tiny.arbitrators:
        idx = [i for i, x in enumerate(d["arbitrator"]) if x == a]
        res = run_trials(
            modules9,
            a,
            np.array([d["seed"][i] for i in idx]),
            p_obstacle=np.array([d["p_obstacle"][i] for i in idx]),
            p_chase=np.array([d["p_chase"][i] for i in idx]),
            world=world,
        )
        stored = {n: np.array([d[n][i] for i in idx]) for n in d}
        for name, col in res.columns().items():
            if name == "perc_collected":  # the engine's percent, stored as a fraction
                name, col = "collected_fraction", collected_fraction(res.collected, res.n_prizes)
            np.testing.assert_array_equal(stored[name], col, err_msg=f"{a} {name}")


def test_manifest_records_config_modules_versions_seeds_and_timings(run, modules9, tiny):
    out, _ = run
    m = load_manifest(out)
    assert m["status"] == "complete"
    assert m["config"] == tiny.to_dict()
    assert m["modules"]["checksum"] == modules9.checksum
    assert m["modules"]["path"].endswith("m.npz")
    assert set(m["versions"]) >= {"modarb", "numpy", "numba", "pyarrow", "python"}
    assert m["seeds"]["root"] == 7 and m["seeds"]["shape"] == [3, 2, 4]
    assert len(m["chunks"]) == 9 == len(plan_chunks(tiny))
    assert all(c["done"] and c["seconds"] >= 0 and c["trials"] == 8 for c in m["chunks"])
    assert m["timings"]["wall_seconds_total"] > 0
    assert [a["status"] for a in m["attempts"]] == ["complete"]
    assert SweepConfig.from_toml(out / "config.toml") == tiny
    assert sorted(p.name for p in (out / "chunks").iterdir()) == sorted(
        f"{c.name}.parquet" for c in plan_chunks(tiny)
    )


def test_missing_chunks_are_rerun_and_nothing_else(run, modules9, tiny):
    out, before = run
    (out / "chunks" / "selection-001.parquet").unlink()
    (out / "trials.parquet").unlink()
    stamp = (out / "chunks" / "voting-002.parquet").stat().st_mtime_ns
    run_sweep(tiny, modules9, out)
    assert load_trials(out).equals(before)
    m = load_manifest(out)
    assert [(a["chunks_found"], a["chunks_run"]) for a in m["attempts"]] == [(0, 9), (8, 1)]
    assert (out / "chunks" / "voting-002.parquet").stat().st_mtime_ns == stamp


def test_a_complete_run_is_left_as_it_is(run, modules9, tiny):
    out, _ = run
    stamp = (out / "trials.parquet").stat().st_mtime_ns
    events = []
    run_sweep(tiny, modules9, out, progress=events.append)
    assert (out / "trials.parquet").stat().st_mtime_ns == stamp
    assert len(load_manifest(out)["attempts"]) == 1
    assert events[-1].chunks_done == events[-1].chunks_total == 9


def test_corrupt_chunks_and_temporaries_are_replaced(run, modules9, tiny):
    out, before = run
    (out / "chunks" / "voting-000.parquet").write_bytes(b"not parquet")
    (out / "chunks" / ".voting-001.parquet.abc.tmp").write_bytes(b"half")
    m = json.loads((out / "manifest.json").read_text())
    m["status"] = "incomplete"
    (out / "manifest.json").write_text(json.dumps(m))
    run_sweep(tiny, modules9, out)
    assert load_trials(out).equals(before)
    assert not list((out / "chunks").glob(".*.tmp"))
    assert load_manifest(out)["attempts"][-1]["chunks_run"] == 1


def test_a_different_sweep_in_the_same_folder_is_refused(run, modules9, tiny):
    out, _ = run
    other = dataclasses.replace(tiny, maps=5, p_chase=(0.5,))
    with pytest.raises(ValueError) as info:
        run_sweep(other, modules9, out)
    msg = str(info.value)
    assert "holds a different sweep" in msg and "maps (run: 4, now: 5)" in msg
    assert "p_chase (run: [0.5, 1.0], now: [0.5])" in msg and "seed" not in msg
    # Where it runs may change between attempts.
    run_sweep(dataclasses.replace(tiny, workers=3), modules9, out)


def test_a_folder_of_the_earlier_flat_config_form_resumes(run, modules9, tiny):
    """A run folder whose manifest and config.toml hold the world's fields flat, as sweeps
    wrote them before the world was one value, is the same sweep: it resumes."""
    out, before = run
    flat = tiny.flat()
    m = json.loads((out / "manifest.json").read_text())
    assert m["config"]["world"]["max_steps"] == 60 and m["identity"]["config"]["max_steps"] == 60
    m["config"] = flat
    m["status"] = "incomplete"
    (out / "manifest.json").write_text(json.dumps(m))
    lines = [f"{k} = {json.dumps(v)}" for k, v in flat.items() if v is not None]
    (out / "config.toml").write_text("\n".join(lines) + "\n")
    assert "[world]" not in (out / "config.toml").read_text()
    assert SweepConfig.from_toml(out / "config.toml") == tiny
    (out / "chunks" / "voting-000.parquet").unlink()
    run_sweep(SweepConfig.from_toml(out / "config.toml"), modules9, out)
    assert load_trials(out).equals(before)
    assert load_manifest(out)["attempts"][-1]["chunks_run"] == 1


def test_other_modules_are_refused(run, tiny):
    out, _ = run
    other = train_modules(size=9, episodes=1)
    with pytest.raises(ValueError, match="modules checksum"):
        run_sweep(tiny, other, out)


def test_a_folder_that_is_not_a_run_is_refused(tiny, modules9, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not empty and is not a sweep run folder"):
        run_sweep(tiny, modules9, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_an_unwritable_place_is_refused_before_anything_runs(tiny, modules9, tmp_path):
    (tmp_path / "file").write_text("")
    for out in (tmp_path / "file", tmp_path / "file" / "run"):
        with pytest.raises(ValueError, match=r"^out: "):
            run_sweep(tiny, modules9, out)


def test_modules_the_engine_cannot_play_are_refused_first(tiny, tmp_path):
    from modarb.modules import PRIZE

    prize_only = train_modules(classes=(PRIZE,), size=5, episodes=1)
    with pytest.raises(ValueError, match="exactly one module class on plane 'obstacle'"):
        run_sweep(tiny, prize_only, tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_progress_reports_every_chunk(tiny, modules9, tmp_path):
    events = []
    run_sweep(tiny, modules9, tmp_path / "run", progress=events.append)
    assert [e.chunks_done for e in events] == list(range(10))
    assert [e.trials_done for e in events] == [8 * k for k in range(10)]
    assert all(e.chunks_total == 9 and e.trials_total == 72 for e in events)
    assert events[-1].trials_per_second > 0


def test_load_trials_refuses_an_incomplete_run(run):
    out, _ = run
    m = json.loads((out / "manifest.json").read_text())
    m["status"] = "incomplete"
    m["chunks"][0]["done"] = False
    (out / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(ValueError, match=r"incomplete \(8 of 9 chunks\).*run the same sweep"):
        load_trials(out)
    with pytest.raises(ValueError, match="not a sweep run folder"):
        load_manifest(out / "chunks")


@pytest.mark.slow
def test_worker_processes_give_the_same_table(run, modules9, tiny, tmp_path):
    _, ref = run
    out = run_sweep(dataclasses.replace(tiny, workers=2), modules9, tmp_path / "w2")
    assert load_trials(out).equals(ref)
    hosts = {(c["host"], c["pid"]) for c in load_manifest(out)["chunks"]}
    assert len(hosts) >= 2  # really ran in other processes


@pytest.mark.slow
def test_workers_are_capped_at_the_cores_and_the_chunks_and_the_sweep_says_so(
    run, modules9, tiny, tmp_path
):
    from modarb.experiments.backends import LocalBackend, usable_cores

    _, ref = run
    assert LocalBackend(modules9, tiny.world, workers=1_000_000).workers == usable_cores()
    lines: list[str] = []
    cfg = dataclasses.replace(tiny, workers=1_000_000)
    out = run_sweep(cfg, modules9, tmp_path / "many", log=lines.append)
    used = min(usable_cores(), len(plan_chunks(tiny)))
    said = [line for line in lines if line.startswith("workers: ")]
    assert said == [
        f"workers: {used} of the 1,000,000 asked for ({usable_cores()} usable cores, 9 chunks "
        f"to run; more processes would only share the cores)"
    ]
    attempt = load_manifest(out)["attempts"][-1]
    assert (attempt["workers"], attempt["workers_used"]) == (1_000_000, used)
    assert load_trials(out).equals(ref)


def test_numba_threads_are_shared_between_workers():
    import numba

    n = numba.config.NUMBA_NUM_THREADS
    assert numba_threads_per_worker(1) == n
    assert numba_threads_per_worker(2) == max(1, n // 2)
    assert numba_threads_per_worker(10 * n) == 1


def test_missing_ray_is_a_clear_error(tiny, modules9, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ValueError, match=r"pip install 'modarb\[ray\]'"):
        run_sweep(dataclasses.replace(tiny, backend="ray"), modules9, tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_a_folder_left_before_the_first_manifest_is_taken_over(tiny, modules9, tmp_path, run):
    # An attempt killed while its backend started leaves the lock (and maybe temporaries).
    out = tmp_path / "early"
    out.mkdir()
    (out / ".lock").write_text("")
    (out / "chunks").mkdir()
    (out / ".manifest.json.x1.tmp").write_text("{")
    run_sweep(tiny, modules9, out)
    assert load_trials(out).equals(run[1])


def test_a_backend_that_cannot_start_leaves_no_folder(tiny, modules9, tmp_path, monkeypatch):
    from modarb.experiments import runner

    class Broken:
        def __enter__(self):
            raise ValueError("address: cannot start or reach Ray at nowhere (refused)")

        def __exit__(self, *exc):
            return None

    monkeypatch.setattr(runner, "_open_backend", lambda config, modules, chunks, log: Broken())
    with pytest.raises(ValueError, match="cannot start or reach Ray"):
        run_sweep(tiny, modules9, tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_protocol_agent_at_the_centre_predator_top_left_same_map_counts(run, tiny):
    from modarb.domain import draw_map

    _, t = run
    d = t.slice(0, 10).to_pydict()  # first arbitrator, first settings
    for seed, po, n_prizes, n_obs in zip(
        d["seed"], d["p_obstacle"], d["n_prizes"], d["n_obstacles"], strict=True
    ):
        size = tiny.world.size
        rows = draw_map(size, tiny.world.p_prize, po, seed).to_text().splitlines()
        assert rows[0][0] == "X" and rows[size // 2][size // 2] == "A"
        text = "".join(rows)
        assert (text.count("*"), text.count("#")) == (n_prizes, n_obs)


def test_a_dense_prize_world_with_few_obstacles_runs(modules9, tmp_path):
    config = SweepConfig(
        arbitrators="voting",
        maps=2,
        p_obstacle="0,0.05",
        p_chase="1",
        world={"p_prize": 0.9, "max_steps": 30},
    )
    t = load_trials(run_sweep(config, modules9, tmp_path / "run"))
    assert t.num_rows == 4 and min(t["n_prizes"].to_pylist()) > 40


# --- damage that still parses, a damaged table, a lost manifest --------------------------


def _rewrite_chunk(path, change):
    """Rewrite a chunk as valid Parquet with its metadata (and so its stored digest) kept
    but its rows changed by ``change(dict of columns)``: as a flipped byte would."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    cols = {n: table.column(n).to_numpy(zero_copy_only=False).copy() for n in table.schema.names}
    change(cols)
    cols["arbitrator"] = pa.array(list(cols["arbitrator"]), type=pa.string())
    pq.write_table(pa.table(cols, schema=table.schema), path)


def test_a_chunk_whose_rows_were_changed_is_rerun_not_reused(run, modules9, tiny):
    out, before = run
    victim = out / "chunks" / "voting-001.parquet"
    _rewrite_chunk(victim, lambda c: c["steps"].__setitem__(0, c["steps"][0] + 1))
    (out / "chunks" / "selection-002.parquet").unlink()
    (out / "trials.parquet").unlink()
    run_sweep(tiny, modules9, out)
    assert load_trials(out).equals(before)
    assert load_manifest(out)["attempts"][-1]["chunks_run"] == 2


def test_every_chunk_entry_of_the_manifest_records_its_digest(run):
    out, _ = run
    from modarb.experiments.storage import content_digest, read_chunk

    for c in load_manifest(out)["chunks"]:
        rows = read_chunk(out / "chunks" / f"{c['name']}.parquet")
        assert c["content_sha256"] == content_digest(rows)


@pytest.mark.parametrize("damage", ["garbage", "flip", "missing"])
def test_a_damaged_table_of_a_complete_run_is_rebuilt_from_its_chunks(run, modules9, tiny, damage):
    out, before = run
    path = out / "trials.parquet"
    data = bytearray(path.read_bytes())
    if damage == "garbage":
        path.write_bytes(b"not parquet at all")
    elif damage == "flip":
        data[len(data) // 3] ^= 0x01
        path.write_bytes(bytes(data))
    else:
        path.unlink()
    with pytest.raises(ValueError, match="damaged or missing; run the same sweep command again"):
        load_trials(out)
    run_sweep(tiny, modules9, out)
    assert load_trials(out).equals(before)
    m = load_manifest(out)
    assert m["status"] == "complete" and m["attempts"][-1]["chunks_run"] == 0


def test_a_run_whose_manifest_was_deleted_is_recovered_from_its_chunks(run, modules9, tiny):
    out, before = run
    (out / "manifest.json").unlink()
    (out / "trials.parquet").unlink()
    run_sweep(tiny, modules9, out)
    assert load_trials(out).equals(before)
    attempt = load_manifest(out)["attempts"][-1]
    assert (attempt["chunks_found"], attempt["chunks_run"]) == (9, 0)


def test_chunks_of_another_sweep_without_a_manifest_are_refused_and_kept(run, modules9, tiny):
    out, _ = run
    (out / "manifest.json").unlink()
    stored = sorted(p.name for p in (out / "chunks").iterdir())
    with pytest.raises(ValueError, match="not a sweep run folder of this sweep"):
        run_sweep(dataclasses.replace(tiny, seed=8), modules9, out)
    assert sorted(p.name for p in (out / "chunks").iterdir()) == stored


def _as_earlier_file(out, t):
    """Rewrite a run's trials as files were before rates were fractions and before
    cum_reward_published was stored: perc_collected in percent in its place."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    i = t.column_names.index("collected_fraction")
    perc = pa.array(100.0 * t.column("collected_fraction").to_numpy())
    legacy = t.set_column(i, "perc_collected", perc).drop_columns(["cum_reward_published"])
    pq.write_table(legacy, out / "trials.parquet")
    manifest = json.loads((out / "manifest.json").read_text())
    manifest.pop("trials_sha256", None)  # older runs have no table checksum
    (out / "manifest.json").write_text(json.dumps(manifest))


def test_a_run_written_in_the_earlier_units_loads_as_a_new_one(run):
    out, t = run
    _as_earlier_file(out, t)
    again = load_trials(out)
    assert again.schema.remove_metadata() == TRIAL_SCHEMA
    assert again.equals(t.replace_schema_metadata(None))
    fraction = again.column("collected_fraction").to_numpy()
    assert 0.0 < fraction.max() <= 1.0


def test_cum_reward_published_counts_the_runs_own_r_predator(tiny, modules9, tmp_path):
    """r_predator = -50: the stored published count adds 100 per capture (not 200), the
    summary reads it as stored, and an earlier file derives it from the recorded -50."""
    from modarb.analysis import load_run
    from modarb.analysis.summary import summarize

    config = tiny.updated(r_predator=-50.0, p_chase="1.0")
    out = run_sweep(config, modules9, tmp_path / "run")
    t = load_trials(out)
    cum = t.column("cum_reward").to_numpy()
    captured = t.column("captured").to_numpy(zero_copy_only=False)
    assert captured.any()  # a capture tells -50 from -100
    published = t.column("cum_reward_published").to_numpy()
    np.testing.assert_array_equal(published, cum + 100.0 * captured)
    s = summarize(load_run(out).trials).to_pylist()
    arb = np.asarray(t.column("arbitrator").to_pylist())
    po = t.column("p_obstacle").to_numpy()
    for row in s:
        sel = (arb == row["arbitrator"]) & (po == row["p_obstacle"])
        assert row["cum_reward_published_mean"] == pytest.approx(published[sel].mean())
    _as_earlier_file(out, t)
    np.testing.assert_array_equal(
        load_trials(out).column("cum_reward_published").to_numpy(), published
    )


def test_a_complete_intact_run_is_not_read_again(run, modules9, tiny, monkeypatch):
    from modarb.experiments import storage

    out, _ = run
    read = []
    real = storage.read_verified_chunk
    monkeypatch.setattr(storage, "read_verified_chunk", lambda p: read.append(p) or real(p))
    events = []
    run_sweep(tiny, modules9, out, progress=events.append)
    assert read == [] and events[-1].chunks_done == events[-1].chunks_total == 9
    (out / "trials.parquet").write_bytes(b"damaged")  # now the chunks are needed
    run_sweep(tiny, modules9, out)
    assert len(read) == 9
