"""modarb loads only the SB3 model files it wrote itself, unless told to trust one."""

import json
import shutil

import pytest

from modarb.baselines.deep import BaselineConfig, _make_model, _vec_env, load_model, save_model
from modarb.baselines.trust import check_trusted, sidecar_path


@pytest.fixture(scope="module")
def tiny_model():
    config = BaselineConfig(algo="ppo", timesteps=1, n_envs=1, hidden=(8,), world={"size": 5})
    return _make_model(config, _vec_env(config))


def test_a_model_modarb_saved_loads(tiny_model, tmp_path):
    path = save_model(tiny_model, tmp_path / "model.zip", "ppo", timesteps=0)
    side = json.loads(sidecar_path(path).read_text())
    assert side["algo"] == "ppo" and len(side["sha256"]) == 64 and side["hmac_sha256"]
    assert type(load_model(path)).__name__ == "PPO"


def test_a_file_without_sidecar_is_refused_unless_trusted(tiny_model, tmp_path):
    path = save_model(tiny_model, tmp_path / "a" / "model.zip", "ppo")
    foreign = tmp_path / "b" / "model.zip"
    foreign.parent.mkdir()
    shutil.copy(path, foreign)
    with pytest.raises(ValueError, match=r"refusing to load .* no modarb sidecar.*--trust"):
        load_model(foreign)
    assert type(load_model(foreign, algo="ppo", trust=True)).__name__ == "PPO"


def test_an_edited_file_is_refused(tiny_model, tmp_path):
    path = save_model(tiny_model, tmp_path / "model.zip", "ppo")
    with open(path, "ab") as fh:
        fh.write(b"\0")
    with pytest.raises(ValueError, match="changed after modarb wrote it"):
        check_trusted(path)


def test_a_sidecar_signed_with_another_key_is_refused(tiny_model, tmp_path, monkeypatch):
    path = save_model(tiny_model, tmp_path / "model.zip", "ppo")
    monkeypatch.setenv("MODARB_KEY_FILE", str(tmp_path / "someone-else"))
    save_model(tiny_model, tmp_path / "other.zip", "ppo")  # makes the other key
    with pytest.raises(ValueError, match="not written by modarb for this user"):
        check_trusted(path)
    side = json.loads(sidecar_path(path).read_text())
    side["hmac_sha256"] = "0" * 64
    sidecar_path(path).write_text(json.dumps(side))
    with pytest.raises(ValueError, match="signature does not match"):
        load_model(path)
