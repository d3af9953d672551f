"""Which model files modarb agrees to load: only the ones it wrote for this user.

A Stable-Baselines3 model file is a zip archive whose ``data`` entry may hold cloudpickled
Python objects (schedules, classes); loading one can run code its author put there. modarb
therefore writes every model file through :func:`write_sidecar`, which puts beside
``NAME.zip`` a sidecar ``NAME.zip.modarb.json`` with the archive's SHA-256, the modarb
version and a tag: HMAC-SHA256, under a key that only this user holds, of the archive's
digest and the sidecar's fields. :func:`check_trusted` refuses an archive unless its sidecar
exists, names this archive's exact bytes and carries a tag made with this user's key. A file
from elsewhere (a download, a colleague's run folder, an archive edited after modarb wrote
it) fails, and loads only when the caller passes ``trust=True`` (``--trust`` on the command
line), saying that they vouch for it.

The key is ``$MODARB_KEY_FILE`` if set, else ``$XDG_CONFIG_HOME/modarb/model-key`` (default
``~/.config/modarb/model-key``): 32 random bytes, created on the first save with mode 0600.
It signs nothing but modarb's own sidecars.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
from pathlib import Path
from typing import Any

from modarb._atomic import atomic_write, sha256_file
from modarb._version import __version__

SIDECAR_SUFFIX = ".modarb.json"
SIDECAR_FORMAT = "modarb-model-sidecar"
KEY_BYTES = 32


def sidecar_path(model: str | os.PathLike[str]) -> Path:
    """Where the sidecar of model archive ``model`` lives: ``model`` + ``.modarb.json``."""
    p = Path(model)
    return p.with_name(p.name + SIDECAR_SUFFIX)


def key_path() -> Path:
    """The file of this user's signing key (see the module docstring)."""
    env = os.environ.get("MODARB_KEY_FILE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "modarb" / "model-key"


def _key(create: bool) -> bytes | None:
    path = key_path()
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        if not create:
            return None
        path.parent.mkdir(parents=True, exist_ok=True)
        data = secrets.token_bytes(KEY_BYTES)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:  # another process made it first
            return _key(create=False)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
    if len(data) < KEY_BYTES:
        raise ValueError(f"modarb's model key {str(path)!r} is shorter than {KEY_BYTES} bytes")
    return data


def _tag(key: bytes, fields: dict[str, Any]) -> str:
    body = json.dumps(fields, sort_keys=True).encode()
    return hmac.new(key, body, hashlib.sha256).hexdigest()


def write_sidecar(model: str | os.PathLike[str], algo: str, **facts: Any) -> Path:
    """Write the sidecar that lets modarb load ``model`` again (see the module docstring).

    ``facts`` (JSON values, e.g. the training steps so far) are recorded and signed too.
    """
    path = Path(model)
    fields = {
        "format": SIDECAR_FORMAT,
        "file": path.name,
        "sha256": sha256_file(path),
        "algo": algo,
        "modarb_version": __version__,
        **facts,
    }
    key = _key(create=True)
    assert key is not None
    doc = {**fields, "hmac_sha256": _tag(key, fields)}
    text = json.dumps(doc, indent=2) + "\n"
    return atomic_write(sidecar_path(path), lambda fh: fh.write(text.encode()))


def check_trusted(model: str | os.PathLike[str], trust: bool = False) -> dict[str, Any]:
    """The sidecar's fields if modarb wrote ``model`` for this user; else ``ValueError``.

    With ``trust=True`` a missing or failing sidecar is accepted (the caller vouches for the
    file) and the fields found, if any, are returned.
    """
    path = Path(model)
    if not path.is_file():
        raise ValueError(f"model file {str(path)!r} does not exist")
    side = sidecar_path(path)
    why: str | None = None
    doc: dict[str, Any] = {}
    try:
        loaded = json.loads(side.read_text())
        doc = loaded if isinstance(loaded, dict) else {}
    except FileNotFoundError:
        why = f"it has no modarb sidecar {side.name}"
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        why = f"its sidecar {side.name} is unreadable"
    if why is None:
        fields = {k: v for k, v in doc.items() if k != "hmac_sha256"}
        key = _key(create=False)
        if doc.get("format") != SIDECAR_FORMAT:
            why = f"{side.name} is not a modarb sidecar"
        elif fields.get("sha256") != sha256_file(path):
            why = "the file changed after modarb wrote it (SHA-256 differs from its sidecar)"
        elif key is None or not hmac.compare_digest(
            str(doc.get("hmac_sha256", "")), _tag(key, fields)
        ):
            why = "its sidecar was not written by modarb for this user (signature does not match)"
    if why is not None and not trust:
        raise ValueError(
            f"refusing to load {str(path)!r}: {why}; SB3 model files can run pickled code, so "
            f"modarb loads only files it wrote itself (pass --trust if you vouch for this one)"
        )
    return doc


__all__ = ["check_trusted", "key_path", "sha256_file", "sidecar_path", "write_sidecar"]
