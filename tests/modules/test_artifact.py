"""Modules files: safe to load, refused with one line when damaged."""

import json
import pickle
import zipfile

import numpy as np
import pytest

from modarb.modules import ModulesFileError, load_modules


def test_round_trip_keeps_tables_config_and_checksum(modules5, tmp_path):
    path = modules5.save(tmp_path / "m.npz")
    back = load_modules(path)
    assert back.names == modules5.names
    assert back.config == modules5.config
    assert back.checksum == modules5.checksum
    for n in back.names:
        np.testing.assert_array_equal(back.tables[n], modules5.tables[n])
        np.testing.assert_array_equal(back.weights[n], modules5.weights[n])


def test_missing_file(tmp_path):
    with pytest.raises(ModulesFileError, match="does not exist"):
        load_modules(tmp_path / "nope.npz")


def test_truncated_file(modules5, tmp_path):
    path = modules5.save(tmp_path / "m.npz")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModulesFileError) as err:
        load_modules(path)
    assert "\n" not in str(err.value)


def test_checksum_mismatch(modules5, tmp_path):
    path = modules5.save(tmp_path / "m.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["q/prize"] = arrays["q/prize"].copy()
    arrays["q/prize"][0, 0] += 1.0
    np.savez(path, **arrays)
    with pytest.raises(ModulesFileError, match="checksum"):
        load_modules(path)


def test_tampered_metadata(modules5, tmp_path):
    path = modules5.save(tmp_path / "m.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays["meta"].tobytes())
    meta["classes"][0]["gamma"] = 0.9
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(path, **arrays)
    with pytest.raises(ModulesFileError, match="checksum"):
        load_modules(path)


class _Boom:
    def __reduce__(self):
        return (exec, ("import pathlib; pathlib.Path('PWNED').write_text('x')",))


def test_pickled_object_array_is_refused_without_running_it(modules5, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = modules5.save(tmp_path / "m.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    evil = np.empty(1, dtype=object)
    evil[0] = _Boom()
    arrays["q/prize"] = evil
    np.savez(path, **arrays)
    with pytest.raises(ModulesFileError, match="pickle"):
        load_modules(path)
    assert not (tmp_path / "PWNED").exists()


def test_a_plain_pickle_is_not_a_modules_file(tmp_path):
    path = tmp_path / "m.npz"
    path.write_bytes(pickle.dumps({"q": 1}))
    with pytest.raises(ModulesFileError):
        load_modules(path)


def test_wrong_format_version(modules5, tmp_path):
    path = modules5.save(tmp_path / "m.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays["meta"].tobytes())
    meta["format_version"] = 99
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(path, **arrays)
    with pytest.raises(ModulesFileError, match="format version 99"):
        load_modules(path)


def test_zip_without_metadata(tmp_path):
    path = tmp_path / "m.npz"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("x.npy", b"junk")
    with pytest.raises(ModulesFileError):
        load_modules(path)
