"""Checkpoints: weights and training state (flax msgpack) plus config, fingerprint and history.

A checkpoint directory holds ``state-<hash>.msgpack`` and ``meta.json``, the manifest written last
that names the state file with its SHA-256 and episode count; see ``save``. Loading verifies the
hash and refuses non-finite values.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import serialization

from trafficjax.dqn.config import LearnerConfig
from trafficjax.errors import ConfigError
from trafficjax.fileio import atomic_write, read_json, write_json
from trafficjax.network import Network

STATE_PREFIX = "state-"  # state files are state-<first 16 hex digits of their SHA-256>.msgpack
META_FILE = "meta.json"
FORMAT = 2  # checkpoint layout version (1: state.msgpack + meta.json without a hash)


def fingerprint(net: Network, speeds_kmh, n_features: int, model: str) -> str:
    """What a policy depends on: links, super-segments, cell counts, speed set, features, model.

    Demand is deliberately left out: a policy trained on one pattern may be evaluated on another.
    """
    topo = net.topo
    parts = [model, topo.link_ids, topo.group_ids, topo.n_cells, topo.origin_ids, tuple(speeds_kmh), n_features]
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:16]


def _is_key(x) -> bool:
    return hasattr(x, "dtype") and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def _keys_to_data(tree):
    """Typed PRNG keys are not serialisable: store their raw key data."""

    def data(x):
        if not _is_key(x):
            return x
        return jax.eval_shape(jax.random.key_data, x) if isinstance(x, jax.ShapeDtypeStruct) else jax.random.key_data(x)

    return jax.tree.map(data, tree)


def _data_to_keys(tree, template):
    return jax.tree.map(lambda x, t: jax.random.wrap_key_data(x) if _is_key(t) else x, tree, template)


def _state_name(digest: str) -> str:
    return f"{STATE_PREFIX}{digest[:16]}.msgpack"


def _finite_or_raise(tree, where: str) -> None:
    """Refuse a state whose floating-point leaves hold NaN or ±inf (diverged or corrupted weights)."""
    for path, leaf in jax.tree_util.tree_leaves_with_path(tree):
        floating = isinstance(leaf, np.ndarray | jax.Array) and jnp.issubdtype(leaf.dtype, jnp.floating)
        if floating and not bool(np.isfinite(np.asarray(leaf)).all()):
            raise ConfigError(f"{where}: non-finite values (NaN or inf) in {jax.tree_util.keystr(path)}")


def save(directory: str | Path, state, config: LearnerConfig, *, fingerprint: str, regime: str, history: list) -> Path:
    """Commit the training state and its metadata to ``directory`` as one checkpoint.

    The state goes to a file named by its content hash, then ``meta.json`` (the manifest: episode,
    state file, SHA-256, config, history) replaces the old one, then older state files are removed.
    Each write is a temporary file and a rename, so a kill at any point leaves the previous
    checkpoint or the new one, whole. A state with non-finite values is refused (nothing written).
    """
    directory = Path(directory)
    _finite_or_raise(
        {"params": state.params, "target_params": getattr(state, "target_params", None)},
        f"{directory}: training diverged at episode {len(history)}; not saved (the last checkpoint is kept)",
    )
    data = serialization.to_bytes(_keys_to_data(state))
    digest = hashlib.sha256(data).hexdigest()
    name = _state_name(digest)
    atomic_write(directory / name, data)
    meta = {
        "format": FORMAT,
        "episode": len(history),
        "state_file": name,
        "state_sha256": digest,
        "config": config.to_dict(),
        "fingerprint": fingerprint,
        "regime": regime,
        "history": history,
    }
    write_json(directory / META_FILE, meta)
    remove_stale(directory)
    return directory


def remove_stale(directory: str | Path) -> list[Path]:
    """Delete temporary files of interrupted writes and state files no manifest names; returns them."""
    directory = Path(directory)
    try:
        keep = read_json(directory / META_FILE).get("state_file")
    except (OSError, ValueError, AttributeError):
        keep = None  # no readable manifest: keep every state file, only temporaries go
    stale = [p for p in directory.glob(f".{STATE_PREFIX}*") if p.is_file()]
    stale += [p for p in directory.glob(f".{META_FILE}.*") if p.is_file()]
    if keep is not None:
        stale += [p for p in directory.glob(f"{STATE_PREFIX}*.msgpack") if p.name != keep]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def _directory(path: str | Path) -> Path:
    path = Path(path)
    is_file = path.name == META_FILE or (path.name.startswith(STATE_PREFIX) and path.suffix == ".msgpack")
    directory = path.parent if is_file else path
    if not (directory / META_FILE).is_file():
        raise ConfigError(f"{path}: not a trafficjax DQN checkpoint (no {META_FILE}); `trafficjax train` makes one")
    return directory


_META_KEYS = ("format", "episode", "state_file", "state_sha256", "config", "fingerprint", "regime", "history")


def load_meta(path: str | Path) -> dict:
    """The manifest of a checkpoint: config (a ``DQNConfig`` or ``PQNConfig``, by its ``"algorithm"``),
    fingerprint, regime, history, episode."""
    file = _directory(path) / META_FILE
    try:
        meta = read_json(file)
        if not isinstance(meta, dict):
            raise ValueError("not a JSON object")
        missing = [k for k in _META_KEYS if k not in meta]
        if missing:
            raise ValueError(f"missing key(s) {missing}; it was not written by this version of trafficjax")
        if meta["format"] != FORMAT:
            raise ValueError(f"format {meta['format']!r}, this version reads {FORMAT}")
        if not isinstance(meta["history"], list) or meta["episode"] != len(meta["history"]):
            raise ValueError(f"episode {meta['episode']} does not match the {len(meta['history'])} history entries")
        meta["config"] = LearnerConfig.from_dict(meta["config"])
    except (ValueError, KeyError, TypeError) as exc:
        message = str(exc).removeprefix(f"{file}: ")
        raise ConfigError(f"{file}: unreadable checkpoint metadata ({message})") from None
    return meta


# Older PQN states carried a replay buffer and target network set to None; today's have neither.
LEGACY_EMPTY_FIELDS = ("buffer", "target_params")


def _without_legacy_fields(raw):
    """A restored state dict without the empty (``None``) fields older PQN states stored."""
    if not isinstance(raw, dict):
        return raw
    return {k: v for k, v in raw.items() if not (k in LEGACY_EMPTY_FIELDS and v is None)}


def load_state(path: str | Path, template, meta: dict | None = None):
    """Restore a training state shaped like ``template``, verified against the manifest's hash;
    a missing, altered or non-finite state or a shape mismatch is a one-line error naming the file."""
    directory = _directory(path)
    meta = meta or load_meta(directory)
    file = directory / meta["state_file"]
    if not file.is_file():
        raise ConfigError(f"{file}: missing (named by {directory / META_FILE}); the checkpoint is incomplete")
    data = file.read_bytes()
    if hashlib.sha256(data).hexdigest() != meta["state_sha256"]:
        raise ConfigError(f"{file}: content does not match the SHA-256 in {META_FILE}; the file is corrupted")
    try:
        expected = _keys_to_data(template)
        restored = serialization.from_state_dict(expected, _without_legacy_fields(serialization.msgpack_restore(data)))
        pairs = zip(jax.tree_util.tree_leaves_with_path(restored), jax.tree.leaves(expected), strict=True)
        mismatched = [jax.tree_util.keystr(p) for (p, got), want in pairs if np.shape(got) != want.shape]
        if mismatched:
            raise ValueError(f"shapes differ at {', '.join(mismatched[:3])}")
    except (ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{file}: checkpoint does not match this configuration ({exc})") from None
    _finite_or_raise(restored, str(file))
    return _data_to_keys(restored, template)


def check_fingerprint(meta: dict, expected: str, where: str) -> None:
    if meta["fingerprint"] != expected:
        env = meta["config"].env
        raise ConfigError(
            f"{where}: checkpoint was trained for scenario {env.scenario!r} (model {env.model}, speeds "
            f"{list(env.speeds_kmh)} km/h) and does not fit this network or speed set; train a new policy "
            "for it or evaluate on the scenario it was trained on"
        )
