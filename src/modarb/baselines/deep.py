"""A flat deep RL baseline: PPO or DQN (Stable-Baselines3) on the whole grid world.

What a user who does not know modular RL would do: train one network on the whole task, on
the thesis's task distribution (random maps, p_obstacle and p_chase drawn over the thesis's
grid), then play exactly the maps and seeds of a sweep, so its trials sit beside the
arbitrators' in the same tables and figures. docs/baselines.md gives the encoding, network,
tuning budget and measured cost.

A baseline run folder::

    runs/NAME/
      manifest.json           format modarb-baseline: config, training time and env steps,
                              the sweep spec the evaluation played, versions
      model.zip               the trained SB3 model, and model.zip.modarb.json (its sidecar)
      checkpoints/step_*.zip  models saved during training, each with its sidecar
      progress.csv            one line per progress report of training
      curves.png              (modarb baseline) the learning curve drawn from progress.csv by
                              modarb.analysis.curves (success rate and reward of the last
                              200 training episodes against env steps)
      tensorboard/            with tensorboard=True: SB3's TensorBoard logs (rollout/*,
                              train/*) and modarb's progress (modarb/recent_*),
                              tensorboard --logdir DIR
      trials.parquet          evaluation: one row per trial, in the sweep's TRIAL_SCHEMA

Stable-Baselines3 and PyTorch are imported on first use (the ``modarb[baselines]`` extra);
``import modarb`` never needs them. Model files are loaded only through
:func:`load_model`, which refuses files modarb did not write (:mod:`modarb.baselines.trust`).
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from modarb._atomic import atomic_write, atomic_write_rows
from modarb._version import __version__
from modarb.baselines.encoding import egocentric, make_env
from modarb.baselines.trust import check_trusted, write_sidecar
from modarb.domain.config import THESIS_P_CHASE, THESIS_P_OBSTACLE, WorldConfig, check_int
from modarb.domain.rng import MAX_SEED
from modarb.experiments.config import SweepConfig, parse_grid, split_world, world_table
from modarb.experiments.seeds import trial_seeds
from modarb.experiments.storage import read_manifest
from modarb.schema import trials_table, upgrade_trials

ALGOS = ("ppo", "dqn")
EVAL_POLICIES = ("greedy", "sample")
FORMAT = "modarb-baseline"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
MODEL = "model.zip"
TRIALS = "trials.parquet"
PROGRESS = "progress.csv"
CHECKPOINTS = "checkpoints"
CURVES = "curves.png"
TENSORBOARD = "tensorboard"
INSTALL_HINT = 'pip install "modarb[baselines]"'

HYPERPARAMETERS: dict[str, dict[str, Any]] = {
    "ppo": {
        "n_steps": 256,
        "batch_size": 256,
        "n_epochs": 10,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "ent_coef": 0.01,
    },
    "dqn": {
        "learning_rate": 1e-4,
        "buffer_size": 100_000,
        "learning_starts": 10_000,
        "batch_size": 64,
        "gamma": 0.99,
        "train_freq": 1,
        "gradient_steps": 1,
        "target_update_interval": 2_000,
        "exploration_fraction": 0.3,
        "exploration_final_eps": 0.05,
    },
}
"""SB3 options of each algorithm (the rest are SB3's defaults); docs/baselines.md says how
they were chosen. With 8 envs, PPO updates on rollouts of 2048 steps and DQN makes one
gradient step per 8 env steps (SB3's default is one per 4; at that ratio DQN trained at
about 300 env steps/s here, see docs/baselines.md)."""


class BaselinesUnavailable(ImportError):
    """Stable-Baselines3 or PyTorch is not installed."""


def require_sb3() -> Any:
    """Import and return ``stable_baselines3``, or raise :class:`BaselinesUnavailable`
    saying how to install it."""
    try:
        import stable_baselines3
        import torch  # noqa: F401
    except ImportError as exc:
        raise BaselinesUnavailable(
            f"the deep RL baselines need Stable-Baselines3 and PyTorch ({exc.name} is "
            f"missing); install them with: {INSTALL_HINT}"
        ) from None
    return stable_baselines3


def _tuple_grid(value: Any, name: str) -> tuple[float, ...]:
    if isinstance(value, str):
        return parse_grid(value, name)
    return tuple(float(v) for v in value)


BASELINE_WORLD_FIELDS = ("size", "p_prize", "max_steps")
"""The fields of a baseline's training world that may be set."""
TRAIN_WORLD = WorldConfig(max_steps=200)
"""A baseline's default training world: the thesis's, training episodes capped at 200 steps."""


@dataclass(frozen=True)
class BaselineConfig:
    """One deep baseline's training: algorithm, budget, task distribution, network."""

    algo: str = "ppo"
    """Stable-Baselines3 algorithm: 'ppo' or 'dqn'."""
    timesteps: int = 300_000
    """Environment steps of training (all parallel envs together)."""
    name: str | None = None
    """Name in the arbitrator column of the evaluation rows (default: the algorithm)."""
    seed: int = 0
    """Seed of the network's initialisation, SB3's sampling and the training maps."""
    train_p_obstacle: tuple[float, ...] = THESIS_P_OBSTACLE
    """Grid of p_obstacle drawn uniformly per training episode (thesis: 0:0.5:0.05)."""
    train_p_chase: tuple[float, ...] = THESIS_P_CHASE
    """Grid of p_chase drawn uniformly per training episode (thesis: 0.5:1.0:0.05)."""
    world: WorldConfig = TRAIN_WORLD
    """The training world: its ``size``, ``p_prize`` and ``max_steps``, the step cap of a
    training episode (evaluation plays the sweep's world, thesis 1000); the text's rules and
    rewards. A table of those fields is accepted, and so is the earlier flat form
    (``size``, ``p_prize``, ``train_max_steps`` beside the other fields) in
    :meth:`from_dict`."""
    n_envs: int = 8
    """Parallel training envs (in this process)."""
    hidden: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the MLP (policy and value nets for PPO, the Q net for DQN)."""
    checkpoint_every: int = 50_000
    """Save a checkpoint every this many env steps (0: none)."""
    progress_every: int = 10_000
    """Report progress every this many env steps."""
    threads: int = 1
    """PyTorch CPU threads (1: the small network gains nothing from more)."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {', '.join(ALGOS)}, got {self.algo!r}")
        check_int(self.timesteps, "timesteps", 1)
        if self.name is not None and (not isinstance(self.name, str) or not self.name.strip()):
            raise ValueError(f"name must be a non-empty text, got {self.name!r}")
        seed = check_int(self.seed, "seed", 0)
        if seed > MAX_SEED:
            raise ValueError(f"seed must be an integer in [0, 2**63), got {seed}")
        set_(self, "train_p_obstacle", _tuple_grid(self.train_p_obstacle, "train_p_obstacle"))
        set_(self, "train_p_chase", _tuple_grid(self.train_p_chase, "train_p_chase"))
        world = self.world
        if isinstance(world, Mapping):
            _, table = split_world({"world": world}, BASELINE_WORLD_FIELDS)
            world = WorldConfig(**table)
        if not isinstance(world, WorldConfig):
            raise ValueError(f"world must be a WorldConfig or a table of its fields, got {world!r}")
        standard = WorldConfig()
        rewards = ("r_prize", "r_obstacle", "r_predator")
        if world.rules != standard.rules or any(
            getattr(world, r) != getattr(standard, r) for r in rewards
        ):
            raise ValueError(
                "world: a baseline trains under the standard rules and the thesis's rewards; "
                f"set only {', '.join(BASELINE_WORLD_FIELDS)}"
            )
        world = replace(
            world, p_obstacle=max(self.train_p_obstacle), p_chase=max(self.train_p_chase)
        )
        world.require_random_maps()
        set_(self, "world", world)
        check_int(self.n_envs, "n_envs", 1)
        hidden = tuple(self.hidden)
        if not hidden or any(
            isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in hidden
        ):
            raise ValueError(f"hidden must be positive layer widths, got {self.hidden!r}")
        set_(self, "hidden", hidden)
        check_int(self.checkpoint_every, "checkpoint_every", 0)
        check_int(self.progress_every, "progress_every", 1)
        check_int(self.threads, "threads", 1)

    @property
    def label(self) -> str:
        """The arbitrator column's value for this baseline."""
        return self.name or self.algo

    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["world"] = world_table(self.world, BASELINE_WORLD_FIELDS)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BaselineConfig:
        """The config of :meth:`to_dict`, or of the earlier flat form (``size``, ``p_prize``
        and ``train_max_steps`` as fields of their own)."""
        data = dict(data)
        if "train_max_steps" in data:
            if "max_steps" in data or "max_steps" in dict(data.get("world") or {}):
                raise ValueError("train_max_steps and world.max_steps: give one of them")
            data["max_steps"] = data.pop("train_max_steps")
        others, table = split_world(data, BASELINE_WORLD_FIELDS)
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(others) - names)
        if unknown:
            raise ValueError(f"unknown baseline config field(s): {', '.join(unknown)}")
        for name in ("train_p_obstacle", "train_p_chase", "hidden"):
            if isinstance(others.get(name), list):
                others[name] = tuple(others[name])
        return cls(**others, world=WorldConfig(**table))


@dataclass(frozen=True)
class TrainProgress:
    """How far training is, passed to the ``progress`` callback of :func:`train_baseline`."""

    timesteps: int
    total: int
    episodes: int
    elapsed: float
    """Seconds since training started."""
    recent_success: float
    """Success rate of the last (up to) 200 finished training episodes (nan before one)."""
    recent_reward: float
    """Mean cumulative reward of those episodes."""
    recent_length: float
    """Mean length in steps of those episodes."""
    checkpoint: Path | None = None
    """The checkpoint saved at this report, if any."""


TrainCallback = Callable[[TrainProgress], None]


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    return {
        "modarb": __version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def _save_manifest(out: Path, manifest: dict[str, Any]) -> None:
    text = json.dumps(manifest, indent=2) + "\n"
    atomic_write(out / MANIFEST, lambda fh: fh.write(text.encode()))


def load_baseline_manifest(out: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a baseline run folder, or ``ValueError`` saying why not."""
    return read_manifest(out, MANIFEST, FORMAT, FORMAT_VERSION, "baseline run")


def save_model(model: Any, path: Path, algo: str, **facts: Any) -> Path:
    """Save an SB3 model to ``path`` and sign its sidecar (the only way modarb writes one)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.saving.zip")
    model.save(str(tmp))
    os.replace(tmp, path)
    write_sidecar(path, algo, **facts)
    return path


def load_model(path: str | os.PathLike[str], algo: str | None = None, trust: bool = False) -> Any:
    """Load an SB3 model that modarb wrote (see :mod:`modarb.baselines.trust`); a file
    without a matching sidecar is a ``ValueError`` unless ``trust`` is True. ``algo`` is
    needed only for a trusted file whose sidecar does not name it."""
    side = check_trusted(path, trust)
    found = side.get("algo")
    if found in ALGOS:
        if algo is not None and algo != found:
            raise ValueError(f"{str(path)!r} holds a {found} model, not {algo}")
        algo = found
    if algo not in ALGOS:
        raise ValueError(
            f"{str(path)!r}: say which algorithm it holds ({', '.join(ALGOS)}); "
            f"its sidecar does not"
        )
    sb3 = require_sb3()
    cls = sb3.PPO if algo == "ppo" else sb3.DQN
    return cls.load(str(path), device="cpu")


# --- training ---------------------------------------------------------------------------------


def _check_new_folder(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f"out: {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        raise ValueError(
            f"out: {str(out)!r} is not empty and holds no trained baseline; choose a new folder"
        )


def _vec_env(config: BaselineConfig):
    """The training envs, under SB3's ``VecMonitor``: it adds each finished episode's
    return and length to its ``info``, from which SB3 logs its standard
    ``rollout/ep_rew_mean`` and ``rollout/ep_len_mean`` (rewards and steps unchanged)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    def factory(i: int):
        return lambda: make_env(
            size=config.world.size,
            p_prize=config.world.p_prize,
            max_steps=config.world.max_steps,
            p_obstacle=config.train_p_obstacle,
            p_chase=config.train_p_chase,
            seed=int(np.random.SeedSequence(config.seed, spawn_key=(i,)).generate_state(1)[0]),
        )

    return VecMonitor(DummyVecEnv([factory(i) for i in range(config.n_envs)]))


def require_tensorboard() -> None:
    """Raise :class:`BaselinesUnavailable` unless PyTorch can write TensorBoard logs."""
    try:
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401
    except ImportError:
        raise BaselinesUnavailable(
            f"TensorBoard logs need the tensorboard package; install it with: {INSTALL_HINT}"
        ) from None


def _make_model(config: BaselineConfig, env: Any, tensorboard_log: Path | None = None) -> Any:
    sb3 = require_sb3()
    kwargs = dict(HYPERPARAMETERS[config.algo])
    policy_kwargs = {"net_arch": list(config.hidden)}
    cls = sb3.PPO if config.algo == "ppo" else sb3.DQN
    return cls(
        "MlpPolicy",
        env,
        policy_kwargs=policy_kwargs,
        seed=config.seed,
        device="cpu",
        verbose=0,
        tensorboard_log=None if tensorboard_log is None else str(tensorboard_log),
        **kwargs,
    )


def _callback(
    config: BaselineConfig,
    out: Path,
    progress: TrainCallback | None,
    rows: list[dict[str, Any]],
    tensorboard: bool = False,
):
    from stable_baselines3.common.callbacks import BaseCallback

    class Reporter(BaseCallback):
        """Counts finished episodes, reports every ``progress_every`` steps and saves
        checkpoints every ``checkpoint_every`` steps (through modarb, with sidecars)."""

        def __init__(self) -> None:
            super().__init__()
            self.t0 = time.perf_counter()
            self.episodes = 0
            self.ret = np.zeros(config.n_envs)
            self.length = np.zeros(config.n_envs, dtype=np.int64)
            self.recent: list[tuple[bool, float, int]] = []
            self.next_report = config.progress_every
            self.next_checkpoint = config.checkpoint_every or None
            self.reported = -1

        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            rewards = np.asarray(self.locals["rewards"], dtype=np.float64)
            dones = np.asarray(self.locals["dones"], dtype=bool)
            infos = self.locals["infos"]
            self.ret += rewards
            self.length += 1
            for i in np.flatnonzero(dones):
                self.episodes += 1
                self.recent.append(
                    (bool(infos[i].get("success")), float(self.ret[i]), int(self.length[i]))
                )
                self.ret[i] = 0.0
                self.length[i] = 0
            del self.recent[:-200]
            n = self.num_timesteps
            saved = None
            if self.next_checkpoint is not None and n >= self.next_checkpoint:
                saved = save_model(
                    self.model,
                    out / CHECKPOINTS / f"step_{n:09d}.zip",
                    config.algo,
                    timesteps=n,
                )
                self.next_checkpoint += config.checkpoint_every
            if n >= self.next_report or saved is not None:
                self.report(saved)
                while self.next_report <= n:
                    self.next_report += config.progress_every
            return True

        def report(self, saved: Path | None = None) -> None:
            if self.num_timesteps == self.reported:
                return
            self.reported = self.num_timesteps
            if self.recent:
                s, r, n_ = (np.asarray(x, dtype=np.float64) for x in zip(*self.recent, strict=True))
                stats = (float(s.mean()), float(r.mean()), float(n_.mean()))
            else:
                stats = (float("nan"),) * 3
            p = TrainProgress(
                timesteps=int(self.num_timesteps),
                total=config.timesteps,
                episodes=self.episodes,
                elapsed=time.perf_counter() - self.t0,
                recent_success=stats[0],
                recent_reward=stats[1],
                recent_length=stats[2],
                checkpoint=saved,
            )
            if tensorboard and self.recent:
                # Written to TensorBoard with SB3's own scalars at its next log dump.
                self.logger.record("modarb/recent_success", p.recent_success)
                self.logger.record("modarb/recent_cum_reward", p.recent_reward)
                self.logger.record("modarb/recent_length", p.recent_length)
            rows.append(
                {
                    "timesteps": p.timesteps,
                    "episodes": p.episodes,
                    "seconds": round(p.elapsed, 3),
                    "recent_success": round(p.recent_success, 4),
                    "recent_cum_reward": round(p.recent_reward, 3),
                    "recent_length": round(p.recent_length, 2),
                }
            )
            if progress is not None:
                progress(p)

    return Reporter()


def _write_progress(out: Path, rows: list[dict[str, Any]]) -> None:
    atomic_write_rows(out / PROGRESS, rows)


def train_baseline(
    config: BaselineConfig,
    out_dir: str | os.PathLike[str],
    progress: TrainCallback | None = None,
    tensorboard: bool = False,
) -> Path:
    """Train ``config``'s baseline into the new (or empty) run folder ``out_dir``.

    Writes ``model.zip`` (with its signed sidecar), checkpoints, ``progress.csv`` (whose
    curve :func:`modarb.analysis.curves.baseline_curve` reads) and the manifest with the
    training's wall time and env steps; with ``tensorboard``, SB3's TensorBoard logs in
    ``tensorboard/`` too (SB3's ``tensorboard_log``). Returns the folder.
    """
    if not isinstance(config, BaselineConfig):
        raise ValueError(f"config must be a BaselineConfig, got {type(config).__name__}")
    if not isinstance(tensorboard, bool):
        raise ValueError(f"tensorboard must be True or False, got {tensorboard!r}")
    require_sb3()
    if tensorboard:
        require_tensorboard()
    import torch

    out = Path(out_dir)
    _check_new_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.threads)
    env = _vec_env(config)
    model = _make_model(config, env, out / TENSORBOARD if tensorboard else None)
    manifest: dict[str, Any] = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "status": "training",
        "created": _now(),
        "config": config.to_dict(),
        "hyperparameters": HYPERPARAMETERS[config.algo],
        "policy": {
            "observation": "egocentric (2m-1) x (2m-1) window, 4 planes, flat (uint8)",
            "network": f"MLP {list(config.hidden)}, tanh (PPO) / relu (DQN), SB3 MlpPolicy",
            "parameters": int(sum(p.numel() for p in model.policy.parameters())),
        },
        "versions": _versions(),
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
    }
    if tensorboard:
        manifest["tensorboard"] = TENSORBOARD
    _save_manifest(out, manifest)
    rows: list[dict[str, Any]] = []
    callback = _callback(config, out, progress, rows, tensorboard)
    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=config.timesteps, callback=callback, tb_log_name=config.label)
    except KeyboardInterrupt:
        manifest["status"] = "interrupted"
        _save_manifest(out, manifest)
        _write_progress(out, rows)
        raise
    seconds = time.perf_counter() - t0
    callback.report()
    save_model(model, out / MODEL, config.algo, timesteps=int(model.num_timesteps))
    _write_progress(out, rows)
    manifest["status"] = "trained"
    manifest["training"] = {
        "seconds": round(seconds, 3),
        "env_steps": int(model.num_timesteps),
        "episodes": callback.episodes,
        "steps_per_second": round(model.num_timesteps / seconds, 1),
        "finished": _now(),
        "threads": config.threads,
    }
    _save_manifest(out, manifest)
    env.close()
    return out


# --- evaluation -------------------------------------------------------------------------------


def sweep_spec(config: SweepConfig) -> dict[str, Any]:
    """The fields of a sweep that fix its maps, seeds and world (what an evaluation must
    share): its grids, map count and seed, and the world's fields (size, p_prize, max_steps,
    the rule set by name and the rewards, :data:`~modarb.experiments.config.WORLD_FIELDS`)."""
    return {
        "maps": config.maps,
        "p_obstacle": list(config.p_obstacle),
        "p_chase": list(config.p_chase),
        **world_table(config.world),
        "seed": config.seed,
    }


def sweep_keys(config: SweepConfig) -> dict[str, np.ndarray]:
    """The setting, map and seed of every trial of one arbitrator of ``config``'s sweep, in
    the sweep's row order (p_obstacle index, p_chase index, map index)."""
    n_obs, n_chase = len(config.p_obstacle), len(config.p_chase)
    seeds = trial_seeds(config.seed, n_obs, n_chase, config.maps)
    po = np.asarray(config.p_obstacle, dtype=np.float64)
    pc = np.asarray(config.p_chase, dtype=np.float64)
    i, j, k = np.meshgrid(
        np.arange(n_obs), np.arange(n_chase), np.arange(config.maps), indexing="ij"
    )
    return {
        "p_obstacle": po[i.ravel()],
        "p_chase": pc[j.ravel()],
        "map_index": k.ravel().astype(np.int64),
        "seed": seeds.reshape(-1),
    }


def _policy_fn(model: Any, algo: str, policy: str) -> Callable[[np.ndarray, list], np.ndarray]:
    import torch

    def act(obs: np.ndarray, rngs: list) -> np.ndarray:
        with torch.no_grad():
            x = torch.as_tensor(obs)
            if algo == "dqn":
                scores = model.policy.q_net(x).numpy()
                return np.argmax(scores, axis=1)
            probs = model.policy.get_distribution(x).distribution.probs.numpy()
        if policy == "greedy":
            return np.argmax(probs, axis=1)
        cum = np.cumsum(probs, axis=1)
        u = np.array([g.random() for g in rngs])
        a = (cum < (u * cum[:, -1])[:, None]).sum(axis=1)
        return np.minimum(a, probs.shape[1] - 1)

    return act


@dataclass
class _Results:
    n: int
    cols: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in (
            "n_prizes",
            "n_obstacles",
            "steps",
            "collected",
            "obstacle_hits",
        ):
            self.cols[name] = np.zeros(self.n, dtype=np.int64)
        for name in ("success", "captured", "truncated"):
            self.cols[name] = np.zeros(self.n, dtype=bool)
        self.cols["cum_reward"] = np.zeros(self.n, dtype=np.float64)


def play_trials(
    act: Callable[[np.ndarray, list], np.ndarray],
    world: WorldConfig,
    seeds: np.ndarray,
    p_obstacle: np.ndarray,
    p_chase: np.ndarray,
    batch: int = 256,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, np.ndarray]:
    """Play one episode per trial in the real env, ``batch`` at a time so the network sees a
    batch of observations per step; trial ``t`` is ``env.reset(seed=seeds[t],
    options={p_obstacle, p_chase})``, the map and predator of the sweep's trial of that seed.

    ``act(obs, rngs)`` maps ``uint8[k, D]`` egocentric observations to ``k`` actions; ``rngs``
    holds each trial's own generator (seeded from its trial seed). The envs play ``world``
    whole: its size, p_prize, step limit, rewards and rule set. Returns the recorded metric
    columns of :data:`~modarb.schema.TRIAL_SCHEMA` (the derived ones are
    :func:`~modarb.schema.trial_columns`'s).
    """
    from modarb.env import PredatorPrizeEnv

    n = len(seeds)
    res = _Results(n)
    c = res.cols
    width = min(batch, n)
    envs = [
        PredatorPrizeEnv(world=world, p_obstacle=float(np.max(p_obstacle)) if n else 0.0)
        for _ in range(width)
    ]
    dim = 4 * (2 * world.size - 1) ** 2
    obs = np.zeros((width, dim), dtype=np.uint8)
    trial = np.full(width, -1, dtype=np.int64)
    rngs: list[Any] = [None] * width
    nxt = 0
    done_count = 0
    every = max(1000, n // 10)

    def start(slot: int) -> None:
        nonlocal nxt
        if nxt >= n:
            trial[slot] = -1
            return
        t = nxt
        nxt += 1
        env = envs[slot]
        o, info = env.reset(
            seed=int(seeds[t]),
            options={"p_obstacle": float(p_obstacle[t]), "p_chase": float(p_chase[t])},
        )
        c["n_prizes"][t] = info["n_prizes"]
        c["n_obstacles"][t] = int(env.trial_arrays[2].sum())
        obs[slot] = egocentric(o)
        trial[slot] = t
        rngs[slot] = np.random.default_rng(np.random.SeedSequence(int(seeds[t]), spawn_key=(1,)))

    for slot in range(width):
        start(slot)
    while True:
        live = np.flatnonzero(trial >= 0)
        if live.size == 0:
            break
        actions = act(obs[live], [rngs[i] for i in live])
        for s, a in zip(live.tolist(), actions.tolist(), strict=True):
            t = int(trial[s])
            o, r, terminated, truncated, info = envs[s].step(int(a))
            c["cum_reward"][t] += r
            if terminated or truncated:
                c["success"][t] = info["success"]
                c["captured"][t] = info["captured"]
                c["truncated"][t] = truncated
                c["steps"][t] = info["steps"]
                c["collected"][t] = info["collected"]
                c["obstacle_hits"][t] = info["obstacle_hits"]
                done_count += 1
                start(int(s))
                if progress is not None and (done_count % every == 0 or done_count == n):
                    progress(done_count, n)
            else:
                obs[s] = egocentric(o)
    return c


def evaluate_model(
    model: Any,
    algo: str,
    name: str,
    config: SweepConfig,
    policy: str = "greedy",
    progress: Callable[[int, int], None] | None = None,
) -> pa.Table:
    """The trials of ``model`` on every map of ``config``'s sweep, as a table in
    :data:`~modarb.schema.TRIAL_SCHEMA` with ``name`` in the arbitrator column, played in
    the sweep's world (rules and rewards included).

    ``policy`` 'greedy' takes the network's best action (DQN: largest Q; PPO: most probable);
    'sample' draws from PPO's action distribution with each trial's own seeded generator.
    """
    if policy not in EVAL_POLICIES:
        raise ValueError(f"policy must be one of {', '.join(EVAL_POLICIES)}, got {policy!r}")
    if algo == "dqn" and policy == "sample":
        raise ValueError("policy 'sample' needs a stochastic policy (ppo); use 'greedy' for dqn")
    keys = sweep_keys(config)
    cols = play_trials(
        _policy_fn(model, algo, policy),
        config.world,
        keys["seed"],
        keys["p_obstacle"],
        keys["p_chase"],
        progress=progress,
    )
    n = len(keys["seed"])
    data: dict[str, Any] = {"arbitrator": pa.array([name] * n, type=pa.string())}
    data.update(keys)
    data.update(cols)
    return trials_table(data, config.world.r_predator)


def evaluate_baseline(
    out_dir: str | os.PathLike[str],
    config: SweepConfig,
    policy: str | None = None,
    trust: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Evaluate the trained model of baseline run ``out_dir`` on ``config``'s sweep maps and
    write ``trials.parquet`` (replacing an earlier evaluation). ``policy`` defaults to
    'greedy' (docs/baselines.md compares it with 'sample' for PPO). Returns the trials path."""
    out = Path(out_dir)
    manifest = load_baseline_manifest(out)
    if manifest.get("status") not in ("trained", "complete"):
        raise ValueError(
            f"baseline run {str(out)!r} has no finished training (status "
            f"{manifest.get('status')!r}); train it again into a new folder"
        )
    algo = manifest["config"]["algo"]
    name = manifest["config"].get("name") or algo
    if policy is None:
        policy = "greedy"
    require_sb3()
    import torch

    torch.set_num_threads(int(manifest["config"].get("threads", 1)))
    model = load_model(out / MODEL, algo=algo, trust=trust)
    t0 = time.perf_counter()
    table = evaluate_model(model, algo, name, config, policy, progress)
    seconds = time.perf_counter() - t0
    path = atomic_write(out / TRIALS, lambda fh: pq.write_table(table, fh))
    keys = sweep_keys(config)
    import hashlib

    manifest["status"] = "complete"
    manifest["eval"] = {
        "sweep": sweep_spec(config),
        "seeds_sha256": hashlib.sha256(keys["seed"].astype("<i8").tobytes()).hexdigest(),
        "policy": policy,
        "trials": table.num_rows,
        "seconds": round(seconds, 3),
        "env_steps": int(np.asarray(table.column("steps")).sum()),
        "finished": _now(),
    }
    _save_manifest(out, manifest)
    return path


def baseline_policy(
    out_dir: str | os.PathLike[str],
    policy: str = "greedy",
    trust: bool = False,
    size: int | None = None,
) -> tuple[str, Callable[[np.ndarray, Any], int]]:
    """The name and the one-observation policy ``act(obs, rng) -> action`` of baseline run
    ``out_dir``'s trained model, for recording demonstrations: ``obs`` is the env's
    observation, ``rng`` a ``numpy.random.Generator`` ('sample' draws from it). With
    ``size``, a model trained for another world size is refused."""
    if policy not in EVAL_POLICIES:
        raise ValueError(f"policy must be one of {', '.join(EVAL_POLICIES)}, got {policy!r}")
    out = Path(out_dir)
    manifest = load_baseline_manifest(out)
    if manifest.get("status") not in ("trained", "complete"):
        raise ValueError(f"baseline run {str(out)!r} has no finished training")
    config = BaselineConfig.from_dict(manifest["config"])
    if size is not None and config.world.size != size:
        raise ValueError(
            f"size must be the baseline's training size {config.world.size} (its network "
            f"sees {config.world.size} x {config.world.size} worlds), got {size}"
        )
    algo = config.algo
    if algo == "dqn" and policy == "sample":
        raise ValueError("policy 'sample' needs a stochastic policy (ppo); use 'greedy' for dqn")
    require_sb3()
    model = load_model(out / MODEL, algo=algo, trust=trust)
    batch = _policy_fn(model, algo, policy)

    def act(obs: np.ndarray, rng: Any) -> int:
        return int(batch(egocentric(obs)[None, :], [rng])[0])

    return str(config.name or algo), act


@dataclass(frozen=True)
class BaselineRun:
    """A finished baseline run folder: its path, manifest and evaluation trials."""

    path: Path
    manifest: dict[str, Any]
    trials: pa.Table

    @property
    def name(self) -> str:
        cfg = self.manifest.get("config", {})
        return str(cfg.get("name") or cfg.get("algo"))


def load_baseline(out_dir: str | os.PathLike[str]) -> BaselineRun:
    """Read a baseline run folder with its evaluation (needs neither SB3 nor PyTorch)."""
    out = Path(out_dir)
    manifest = load_baseline_manifest(out)
    if manifest.get("status") != "complete" or not (out / TRIALS).is_file():
        raise ValueError(
            f"baseline run {str(out)!r} has not been evaluated; run 'modarb baseline --out "
            f"{out}' with the sweep's options to evaluate it"
        )
    spec = manifest.get("eval", {}).get("sweep", {})
    r_predator = spec.get("r_predator", WorldConfig().r_predator)
    try:  # an evaluation written before collected_fraction was stored reads as it is now
        table = upgrade_trials(pq.read_table(out / TRIALS), float(r_predator))
    except (KeyError, TypeError, ValueError, pa.ArrowException):
        raise ValueError(f"{str(out / TRIALS)!r} does not have the trial columns") from None
    return BaselineRun(out, manifest, table)


__all__ = [
    "ALGOS",
    "HYPERPARAMETERS",
    "BaselineConfig",
    "BaselineRun",
    "BaselinesUnavailable",
    "TrainProgress",
    "baseline_policy",
    "evaluate_baseline",
    "evaluate_model",
    "load_baseline",
    "load_baseline_manifest",
    "load_model",
    "play_trials",
    "require_sb3",
    "require_tensorboard",
    "save_model",
    "sweep_keys",
    "sweep_spec",
    "train_baseline",
]
