"""The claims over sweep seeds: per-seed verdicts, the combined verdict on every seed's maps
together, seed-sensitive claims flagged (modarb.analysis.seeds, modarb.studies.sweep_seeds)."""

import numpy as np
import pyarrow.csv as pacsv
from typer.testing import CliRunner

from modarb.analysis.claims import check_claims
from modarb.analysis.seeds import claims_over_seeds, pooled_trials
from modarb.cli import app

from .helpers import synthetic_trials


def test_pooled_trials_keep_each_seed_s_pairs_apart():
    a = synthetic_trials(maps=5, seed=0)
    b = synthetic_trials(maps=5, seed=1)
    pooled = pooled_trials({0: a, 1: b})
    assert pooled.num_rows == a.num_rows + b.num_rows
    maps = pooled.column("map_index").to_numpy()
    np.testing.assert_array_equal(maps[: a.num_rows], a.column("map_index").to_numpy())
    np.testing.assert_array_equal(maps[a.num_rows :], b.column("map_index").to_numpy() + 5)


def test_a_claim_that_flips_with_the_seed_is_flagged_and_combined_on_all_maps():
    """Claim (b) (voting succeeds more than combination where it is harder): voting ahead at
    seed 0, behind at seed 1; the combined verdict is the test on both seeds' maps."""
    arbs = ("combination", "selection", "voting")
    ahead = synthetic_trials(arbitrators=arbs, maps=40, seed=0, skill={"voting": 0.3})
    behind = synthetic_trials(arbitrators=arbs, maps=40, seed=1, skill={"voting": -0.3})
    verdicts = {v.key: v for v in claims_over_seeds({0: ahead, 1: behind})}
    b = verdicts["b"]
    assert b.per_seed == {
        0: next(c.verdict for c in check_claims(ahead) if c.key == "b"),
        1: next(c.verdict for c in check_claims(behind) if c.key == "b"),
    }
    assert b.per_seed[0] != b.per_seed[1] and b.seed_sensitive
    pooled = check_claims(pooled_trials({0: ahead, 1: behind}))
    assert {v.key: v.combined for v in verdicts.values()} == {c.key: c.verdict for c in pooled}
    same = claims_over_seeds({0: ahead, 2: ahead})
    assert not any(v.seed_sensitive for v in same)


def test_claims_over_sweep_seeds_of_a_small_reproduction(tmp_path, modules5):
    """A reproduction folder with a small standard run: seed 1 is swept beside it (resumable:
    a second call sweeps nothing), and the table holds each claim per seed and combined."""
    from modarb.analysis.run import load_run
    from modarb.experiments import SweepConfig, run_sweep
    from modarb.studies.sweep_seeds import claims_over_sweep_seeds

    out = tmp_path / "repro"
    (out / "standard").mkdir(parents=True)
    modules_path = modules5.save(out / "standard" / "modules.npz")
    cfg = SweepConfig(maps=6, p_obstacle=(0.0, 0.2), p_chase=(0.5, 1.0)).updated(size=5)
    run_sweep(cfg, modules5, out / "standard" / "run", modules_path=modules_path)
    said = []
    md = claims_over_sweep_seeds(out, [0, 1], progress=said.append)
    other = out / "standard" / "sweep-seeds" / "seed-1" / "run"
    assert said[0] == f"standard, sweep seed 1: {cfg.n_trials} trials into {other}"
    assert said[-1].startswith(f"standard, sweep seed 1: {cfg.n_trials} trials in ")
    table = pacsv.read_csv(out / "claims_over_seeds.csv").to_pylist()
    assert [r["claim"][:3] for r in table] == ["(a)", "(b)", "(c)", "(d)", "(e)"]
    by_seed = {0: load_run(out / "standard" / "run").trials, 1: load_run(other).trials}
    for row, v in zip(table, claims_over_seeds(by_seed), strict=True):
        assert (row["seed 0"], row["seed 1"], row["combined"]) == (
            v.per_seed[0], v.per_seed[1], v.combined,
        )  # fmt: skip
        assert row["seed-sensitive"] == ("yes" if v.seed_sensitive else "no")
    assert md.read_text().startswith("# The thesis's claims over sweep seeds")
    said.clear()
    claims_over_sweep_seeds(out, [0, 1], progress=said.append)
    assert not any("trials into" in line for line in said)  # nothing swept again
    assert load_run(other).trials.num_rows == cfg.n_trials
    # Each run's verdicts are kept beside it, and trusted only while its manifest and
    # modarb's code are what they were made from.
    import json

    from modarb.studies.sweep_seeds import CLAIMS_FILE, run_verdicts

    kept = json.loads((other / CLAIMS_FILE).read_text())
    assert kept["verdicts"] == {v.key: v.per_seed[1] for v in claims_over_seeds(by_seed)}
    assert run_verdicts(other) == kept["verdicts"]  # read back
    (other / CLAIMS_FILE).write_text(
        json.dumps({**kept, "verdicts": {**kept["verdicts"], "a": "x"}})
    )
    assert run_verdicts(other) == kept["verdicts"]  # an edited verdict is checked again
    assert json.loads((other / CLAIMS_FILE).read_text()) == kept


def test_reproduce_refuses_bad_sweep_seeds_before_running(tmp_path):
    args = ["reproduce", "--out", str(tmp_path / "r"), "--sweep-seeds", "x"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2 and "sweep_seeds" in res.stderr
    assert not (tmp_path / "r").exists()
