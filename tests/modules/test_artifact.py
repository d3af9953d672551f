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


# --- hostile files: bounded reads, strict metadata, one-line errors -------------------


@pytest.fixture(scope="module")
def small():
    """A 3 x 3 set with learned W and a history record: a file of a few kB."""
    from modarb.modules import train_modules

    ms = train_modules(size=3, episodes=1)
    w = {n: np.linspace(0.0, 1.0, ms.tables[n].shape[0]) for n in ms.names}
    return ms.evolve(learned_w=w, record={"kind": "test", "episodes": 3})


def _arrays(path):
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _meta(arrays):
    return json.loads(arrays["meta"].tobytes())


def _with_meta(arrays, meta):
    out = dict(arrays)
    out["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    return out


def test_round_trip_keeps_learned_w_and_history(small, tmp_path):
    back = load_modules(small.save(tmp_path / "m.npz"))
    assert back.checksum == small.checksum and back.history == small.history
    for n in small.names:
        np.testing.assert_array_equal(back.learned_w[n], small.learned_w[n])


@pytest.mark.slow
def test_a_zip_bomb_member_the_metadata_does_not_name_is_refused_unread(modules5, tmp_path):
    # 512 MiB of zeros, deflated to about 0.5 MB, under a name no class has.
    path = modules5.save(tmp_path / "m.npz")
    n = 64 * 2**20
    header = f"{{'descr': '<f8', 'fortran_order': False, 'shape': ({n},), }}"
    header = header + " " * (118 - len(header)) + "\n"
    with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED) as zf:
        with zf.open("q/zz.npy", "w", force_zip64=True) as fh:
            fh.write(b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode())
            block = bytes(2**24)
            for _ in range(n * 8 // len(block)):
                fh.write(block)
    assert path.stat().st_size < 4 * 2**20
    with pytest.raises(ModulesFileError, match=r"does not name: \['q/zz.npy'\]"):
        load_modules(path)


def test_a_header_declaring_a_huge_array_is_refused_before_reading_data(modules5, tmp_path):
    path = modules5.save(tmp_path / "m.npz")
    arrays = _arrays(path)
    meta = arrays.pop("meta")
    header = "{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000000,), }"
    header = header + " " * (118 - len(header)) + "\n"
    with zipfile.ZipFile(path, "w") as zf:
        for k, v in arrays.items():
            if k != "q/prize":
                with zf.open(f"{k}.npy", "w") as fh:
                    np.lib.format.write_array(fh, v)
        prefix = b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little")
        zf.writestr("q/prize.npy", prefix + header.encode())
        with zf.open("meta.npy", "w") as fh:
            np.lib.format.write_array(fh, meta)
    with pytest.raises(ModulesFileError, match=r"'q/prize' of shape \(1000000000000,\)"):
        load_modules(path)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda m: m.update(train_seconds=5), "train_seconds"),
        (lambda m: m.update(train_seconds={"prize": "x"}), "train_seconds"),
        (lambda m: m.update(train_seconds={"nobody": 1.0}), "train_seconds"),
        (lambda m: m.update(train_seconds={"prize": -1.0}), "train_seconds"),
        (lambda m: m.update(extra=1), r"unknown metadata field\(s\) \['extra'\]"),
        (lambda m: m.update(format_version=True), "format version True"),
        (lambda m: m.update(size=10**9), "metadata size"),
        (lambda m: m.update(size="5"), "metadata size"),
        (lambda m: m.pop("train"), r"no metadata field\(s\) \['train'\]"),
        (lambda m: m.update(classes=[]), "classes"),
        (lambda m: m.update(classes="prize"), "classes"),
        (lambda m: m["classes"][0].update(terminal="yes"), r"classes\[0\]\.terminal"),
        (lambda m: m["classes"][0].update(reward=True), r"classes\[0\]\.reward"),
        (lambda m: m["classes"][0].update(colour="red"), r"unknown metadata field.*classes\[0\]"),
        (lambda m: m["train"].update(lam=[0.8]), r"train\.lam"),
        (lambda m: m["train"].update(episodes=1.5), r"train\.episodes"),
        (lambda m: m.update(history={"a": 1}), "history"),
        (lambda m: m.update(history=[1, 2]), "history"),
        (lambda m: m.update(learned_w=["prize"]), r"lacks the member\(s\).*w/prize"),
        (lambda m: m.update(learned_w=["nobody"]), "learned_w"),
        (lambda m: m.update(checksum=12), "malformed checksum"),
        (lambda m: m.update(modarb_version=None), "modarb_version"),
    ],
)
def test_every_metadata_field_is_checked_for_type_and_range(modules5, tmp_path, change, message):
    path = modules5.save(tmp_path / "m.npz")
    arrays = _arrays(path)
    meta = _meta(arrays)
    change(meta)
    np.savez(path, **_with_meta(arrays, meta))
    with pytest.raises(ModulesFileError, match=message) as err:
        load_modules(path)
    assert "\n" not in str(err.value)


def test_metadata_nested_very_deep_is_a_one_line_error(modules5, tmp_path):
    path = modules5.save(tmp_path / "m.npz")
    arrays = _arrays(path)
    text = json.dumps(_meta(arrays))[:-1] + ', "history": ' + "[" * 100_000 + "]" * 100_000 + "}"
    arrays["meta"] = np.frombuffer(text.encode(), dtype=np.uint8)
    np.savez(path, **arrays)
    with pytest.raises(ModulesFileError, match=r"not JSON|history"):
        load_modules(path)


def test_an_array_of_another_dtype_or_shape_is_refused(modules5, tmp_path):
    path = modules5.save(tmp_path / "m.npz")
    arrays = _arrays(path)
    np.savez(path, **{**arrays, "q/prize": arrays["q/prize"].astype(np.float32)})
    with pytest.raises(ModulesFileError, match="dtype '<f4', expected float64"):
        load_modules(path)
    np.savez(path, **{**arrays, "q/prize": arrays["q/prize"][:-1]})
    with pytest.raises(ModulesFileError, match=r"shape \(80, 4\), expected \(81, 4\)"):
        load_modules(path)


@pytest.mark.slow
def test_single_byte_flips_give_only_modules_file_errors(small, tmp_path):
    """Every byte of a small file flipped in turn: each load either gives the very same set
    (a flip in a field the zip reader ignores) or a one-line ModulesFileError."""
    data = small.to_bytes()
    assert len(data) < 8000
    path = tmp_path / "m.npz"
    refused = 0
    for i in range(len(data)):
        flipped = bytearray(data)
        flipped[i] ^= 0xFF
        path.write_bytes(flipped)
        try:
            back = load_modules(path)
        except ModulesFileError as exc:
            assert "\n" not in str(exc)
            refused += 1
            continue
        assert back.checksum == small.checksum and back.train_seconds == small.train_seconds
        for n in small.names:
            np.testing.assert_array_equal(back.tables[n], small.tables[n])
            np.testing.assert_array_equal(back.learned_w[n], small.learned_w[n])
    assert refused > len(data) // 2


def test_loading_from_bytes_is_the_same_as_from_a_file(small, tmp_path):
    from modarb.modules import modules_from_bytes

    back = modules_from_bytes(small.to_bytes())
    assert back.checksum == small.checksum and back.history == small.history
    with pytest.raises(ModulesFileError, match=r"not an \.npz"):
        modules_from_bytes(b"junk")


# --- signed files ---------------------------------------------------------------------

KEY = bytes(range(32))


def test_a_recomputed_checksum_passes_but_a_signature_does_not(modules5, tmp_path):
    """The checksum detects accidents only: a table changed with its checksum recomputed
    loads. A file signed under the user's key refuses it."""
    from modarb.modules.artifact import _checksum

    path = modules5.save(tmp_path / "m.npz", key=KEY)
    assert load_modules(path, key=KEY).checksum == modules5.checksum
    arrays = _arrays(path)
    meta = _meta(arrays)
    arrays["q/prize"] = arrays["q/prize"] + 1.0
    tables = {n: arrays[f"q/{n}"] for n in modules5.names}
    meta["checksum"] = _checksum(meta, tables, modules5.names, {})
    np.savez(path, **_with_meta(arrays, meta))
    assert load_modules(path).checksum != modules5.checksum  # loads: checksum only
    with pytest.raises(ModulesFileError, match="not signed with this key"):
        load_modules(path, key=KEY)


def test_signature_needs_the_same_key_and_a_signed_file(modules5, tmp_path):
    signed = modules5.save(tmp_path / "s.npz", key=KEY)
    plain = modules5.save(tmp_path / "p.npz")
    with pytest.raises(ModulesFileError, match="not signed with this key"):
        load_modules(signed, key=bytes(32))
    with pytest.raises(ModulesFileError, match="is not signed"):
        load_modules(plain, key=KEY)
    assert load_modules(plain).checksum == load_modules(signed).checksum == modules5.checksum
    with pytest.raises(ValueError, match="key must be bytes"):
        modules5.save(tmp_path / "x.npz", key=b"short")


def test_repr_is_one_short_line(modules5):
    text = repr(modules5)
    assert "\n" not in text and len(text) < 300, text
    assert text == (
        "ModuleSet(size 5, standard training, seed 0: prize (prize, reward 10, gamma 0.7), "
        "obstacle (obstacle, reward -10, gamma 0), predator (predator, reward -100, gamma 0.1); "
        f"checksum {modules5.checksum[:12]})"
    )
