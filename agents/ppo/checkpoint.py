"""Checkpoints of a PPO phase: written together, resumed bit for bit, read back without pickle.

**Trust boundary.** A resume reads only JSON, NPZ (``allow_pickle=False``) and PyTorch tensors
(``torch.load(..., weights_only=True)``): a crafted run directory cannot run code through it.
The files written for users, SB3's ``model.zip`` / ``best_model.zip`` and ``vecnormalize.pkl`` /
``best_vecnormalize.pkl``, are pickles (``PPO.load`` and ``VecNormalize.load`` unpickle them:
load them only from your own runs); a resume checks that they are whole (zip CRCs, the pickle's
opcodes, never executed) but does not load them. :func:`load_vecnormalize` reads the statistics'
pickle-free twin, ``vecnormalize.npz``.

A checkpoint is generation k of three files in ``<phase>/checkpoint/`` plus the phase's
``progress.json``:

* ``state-<k>.pt``: the policy's and Adam's ``state_dict`` and PyTorch's CPU generator state;
* ``state-<k>.npz``: arrays: VecNormalize's statistics (:func:`vecnormalize_arrays`), SB3's last
  observation and episode starts, every env's state (:mod:`agents.env_state`), the key of numpy's
  global generator;
* ``state-<k>.json``: the rest: SB3's counters (``num_timesteps``, ``_n_updates``, total
  timesteps, progress), Python's ``random`` and numpy's global generator, the model's action-space
  generator, the envs' generators, the monitor (:meth:`TrainingMonitor.state`: curve, best, costs)
  and the phase's hyperparameters;
* ``progress.json`` (the commit record, written last): phase, decision, seed, ``done``,
  ``env_steps``, ``wall_s`` and the generation with each file's SHA-256.

All of them, ``model.zip``, ``vecnormalize.pkl`` / ``.npz`` and the evaluation curve are written by
one :func:`slip_env.files.write_together` with ``progress.json`` renamed last, and the files of
older generations are removed only after it: a process killed at any moment (SIGINT, SIGTERM,
``kill -9``) leaves a ``progress.json`` that names a complete, matching generation. Checkpoints are
taken at rollout boundaries (before a rollout starts, after the previous update), where SB3's state
is the model, the optimiser, the normaliser, the envs, the last observation and the generators, so
that a resumed phase continues exactly as the uninterrupted one would have.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import pickletools
import random
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from slip_env.checks import one_line
from slip_env.files import is_temp, write_together

from ..env_state import (State, check_arrays, generator_from_state, generator_state, prefixed, unprefixed)
from .monitor import TrainingMonitor, curve_files

FORMAT = 1
"""Version of the checkpoint layout (``progress.json``'s ``format``)."""

CHECKPOINT_DIR = "checkpoint"
"""Sub-directory of a phase holding the checkpoint generations."""

PART_SUFFIXES = (".pt", ".npz", ".json")
"""The files of one generation: ``state-<k>`` with these suffixes."""

ERROR_CHARS = 300
"""Longest error text (of a library reading a damaged file) a checkpoint error quotes."""


def _read_bytes(path: Path) -> bytes:
    """A checkpoint file's bytes, bounded (:func:`slip_env.files.read_input_file`: a regular file
    of at most 100 MB, never blocking on a FIFO); ValueError naming the file otherwise."""
    from slip_env.files import read_input_file

    return read_input_file(path, "checkpoint file")


def part_name(generation: int, suffix: str) -> str:
    """``state-000012.pt`` etc.: the name of one file of a generation."""
    return f"state-{generation:06d}{suffix}"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def damaged(path: Path | str, reason: str) -> ValueError:
    """The one-line error for a checkpoint file that cannot be used."""
    return ValueError(f"damaged checkpoint file {str(path)!r}: {reason}")


# --------------------------------------------------------------------------- random-number state
def rng_state() -> tuple[dict[str, Any], dict[str, np.ndarray], Any]:
    """Python's ``random``, numpy's global generator (SB3 draws its minibatches from it) and
    PyTorch's CPU generator (SB3 samples actions from it): ``(meta, arrays, torch tensor)``."""
    import torch

    version, internal, gauss = random.getstate()
    name, key, pos, has_gauss, cached = np.random.get_state(legacy=True)  # type: ignore[misc]
    meta = {"python": [version, list(internal), gauss],
            "numpy": {"name": name, "pos": int(pos), "has_gauss": int(has_gauss), "cached_gaussian": float(cached)}}
    return meta, {"numpy_key": np.asarray(key, dtype=np.uint32).copy()}, torch.get_rng_state()


def set_rng_state(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray], torch_rng: Any, source: str) -> None:
    """Restore :func:`rng_state`'s output; ValueError naming ``source`` if it does not fit."""
    import torch

    try:
        version, internal, gauss = meta["python"]
        py = (int(version), tuple(int(x) for x in internal), gauss)
        nm = meta["numpy"]
        key = arrays["numpy_key"]
        if nm["name"] != "MT19937" or key.shape != (624,) or key.dtype != np.uint32:
            raise ValueError("numpy's generator state is not MT19937's")
        if not isinstance(torch_rng, torch.Tensor) or torch_rng.dtype != torch.uint8:
            raise ValueError("PyTorch's generator state is not a byte tensor")
        random.setstate(py)
        np.random.set_state(("MT19937", key, int(nm["pos"]), int(nm["has_gauss"]), float(nm["cached_gaussian"])))
        torch.set_rng_state(torch_rng)
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise damaged(source, f"random-number state: {e}") from None


@contextlib.contextmanager
def preserved_rng() -> Iterator[None]:
    """Leave Python's, numpy's and PyTorch's global generators as they were (a check that builds a
    model, which seeds them, must not change what the run draws afterwards)."""
    meta, arrays, t = rng_state()
    try:
        yield
    finally:
        set_rng_state(meta, arrays, t, "(saved generators)")


# --------------------------------------------------------------------------- VecNormalize statistics
VECNORM_FLOATS = ("clip_obs", "clip_reward", "gamma", "epsilon")
VECNORM_FLAGS = ("norm_obs", "norm_reward", "training")


def vecnormalize_arrays(vn: Any) -> dict[str, np.ndarray]:
    """A ``VecNormalize``'s statistics and settings as arrays: ``obs_rms.{mean,var,count}``,
    ``ret_rms.{mean,var,count}``, ``returns`` (each env's running discounted return), the clip
    settings, gamma, epsilon and the flags (0-d arrays)."""
    out: dict[str, np.ndarray] = {}
    for name in _rms_names(vn):
        rms = getattr(vn, name)
        out[f"{name}.mean"] = np.asarray(rms.mean, dtype=np.float64).copy()
        out[f"{name}.var"] = np.asarray(rms.var, dtype=np.float64).copy()
        out[f"{name}.count"] = np.asarray(rms.count, dtype=np.float64)
    out["returns"] = np.asarray(vn.returns, dtype=np.float64).copy()
    for name in VECNORM_FLOATS:
        out[name] = np.asarray(getattr(vn, name), dtype=np.float64)
    for name in VECNORM_FLAGS:
        out[name] = np.asarray(bool(getattr(vn, name)))
    return out


def _rms_names(vn: Any) -> tuple[str, ...]:
    """The running statistics a VecNormalize keeps (``obs_rms`` only when it normalises observations)."""
    if isinstance(getattr(vn, "obs_rms", None), dict):
        raise ValueError("VecNormalize over dict observations is not supported here")
    return ("obs_rms", "ret_rms") if hasattr(vn, "obs_rms") else ("ret_rms",)


def set_vecnormalize_arrays(vn: Any, arrays: Mapping[str, np.ndarray], source: str) -> None:
    """Write :func:`vecnormalize_arrays`' output into ``vn`` (names, shapes and dtypes checked
    against ``vn`` first; ValueError naming ``source``)."""
    check_arrays(vecnormalize_arrays(vn), arrays, source, "VecNormalize statistics")
    for name in _rms_names(vn):
        rms = getattr(vn, name)
        rms.mean = arrays[f"{name}.mean"].copy()
        rms.var = arrays[f"{name}.var"].copy()
        rms.count = float(arrays[f"{name}.count"])
    vn.returns = arrays["returns"].copy()
    for name in VECNORM_FLOATS:
        setattr(vn, name, float(arrays[name]))
    for name in VECNORM_FLAGS:
        setattr(vn, name, bool(arrays[name]))


def npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """``arrays`` as the bytes of an uncompressed ``.npz`` file."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def read_npz(data: bytes, source: str | Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file's bytes, read with ``allow_pickle=False``; ValueError
    naming ``source`` if they are not a whole npz file of plain arrays."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as e:  # zipfile, format and pickle refusals alike: the file cannot be used
        raise damaged(source, f"not a whole npz file of plain arrays ({type(e).__name__}: {e})") from None


def load_vecnormalize(path: str | Path, venv: Any) -> Any:
    """A ``VecNormalize`` around ``venv`` with the statistics of ``vecnormalize.npz`` (or
    ``best_vecnormalize.npz``), read without pickle: the pickle-free counterpart of SB3's
    ``VecNormalize.load(vecnormalize.pkl, venv)`` (as there, the running returns start at 0 for
    ``venv``'s envs)."""
    from stable_baselines3.common.vec_env import VecNormalize

    path = Path(path)
    arrays = read_npz(_read_bytes(path), path)
    if "norm_obs" not in arrays or "norm_reward" not in arrays:
        raise damaged(path, "not a file of VecNormalize statistics (no norm_obs, norm_reward)")
    vn = VecNormalize(venv, norm_obs=bool(arrays["norm_obs"]), norm_reward=bool(arrays["norm_reward"]))
    set_vecnormalize_arrays(vn, {**arrays, "returns": vn.returns}, str(path))
    return vn


def model_weights(path: str | Path, device: str = "cpu") -> dict[str, Any]:
    """The policy weights in an SB3 ``model.zip`` (its ``policy.pth`` member, a PyTorch file of
    tensors), read with ``weights_only=True``: the archive's pickled ``data`` member is not read."""
    import torch

    path = Path(path)
    with zipfile.ZipFile(io.BytesIO(_check_zip(path))) as z:  # (its members' sizes checked)
        data = z.read("policy.pth")
    try:
        out = torch.load(io.BytesIO(data), map_location=device, weights_only=True)
    except Exception as e:  # refusals of pickled code, damage: the file cannot be used
        raise damaged(path, f"policy.pth is not a PyTorch file of weights ({type(e).__name__}: {one_line(e, ERROR_CHARS)})") from None
    if not isinstance(out, dict):
        raise damaged(path, "policy.pth is not a state dict")
    return out


# --------------------------------------------------------------------------- the envs
def vec_env_state(venv: Any) -> State:
    """The full state of a phase's training VecEnv (inside VecNormalize): a
    :class:`agents.vec_env.SlipRunSB3VecEnv` (its :meth:`get_state`) or a ``DummyVecEnv`` of
    :class:`agents.ppo.bandit.EpisodeBandit` (each bandit's, plus pending SB3 seeds)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    if isinstance(venv, DummyVecEnv):
        meta: dict[str, Any] = {"kind": "bandits", "envs": [], "seeds": list(venv._seeds),
                                "options": [dict(o) for o in venv._options]}
        arrays: dict[str, np.ndarray] = {}
        for i, env in enumerate(venv.envs):
            m, a = env.get_state()
            meta["envs"].append(m)
            arrays.update(prefixed(f"{i}.", a))
        return meta, arrays
    meta, arrays = venv.get_state()
    return {"kind": "batched", **meta}, arrays


def set_vec_env_state(venv: Any, state: State, source: str) -> None:
    """Restore :func:`vec_env_state`'s output (same kind and number of envs, else ValueError)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    meta, arrays = state
    kind = "bandits" if isinstance(venv, DummyVecEnv) else "batched"
    if meta.get("kind") != kind:
        raise damaged(source, f"the saved envs are {meta.get('kind')!r}, this phase trains {kind!r}")
    if kind == "batched":
        venv.set_state(({k: v for k, v in meta.items() if k != "kind"}, arrays), source)
        return
    if len(meta["envs"]) != venv.num_envs:
        raise damaged(source, f"the state has {len(meta['envs'])} envs, this phase {venv.num_envs}")
    for i, env in enumerate(venv.envs):
        env.set_state((meta["envs"][i], unprefixed(f"{i}.", arrays)), source)
    venv._seeds, venv._options = list(meta["seeds"]), [dict(o) for o in meta["options"]]


# --------------------------------------------------------------------------- capture / restore
@dataclass
class Checkpoint:
    """One generation read back (and verified) from a phase directory."""

    progress: dict[str, Any]
    meta: dict[str, Any]
    arrays: dict[str, np.ndarray]
    tensors: dict[str, Any] | None
    paths: dict[str, Path]

    @property
    def done(self) -> bool:
        return bool(self.progress.get("done"))

    @property
    def monitor(self) -> dict[str, Any]:
        return self.meta["monitor"]


def capture(model: Any, venv: Any, monitor: Mapping[str, Any], hp: Mapping[str, Any]
            ) -> tuple[dict[str, Any], dict[str, np.ndarray], dict[str, Any]]:
    """Everything a resume needs, as ``(json meta, arrays, tensors)``."""
    rng_meta, rng_arrays, torch_rng = rng_state()
    env_meta, env_arrays = vec_env_state(venv.venv)
    has_obs = model._last_obs is not None
    sb3 = {"num_timesteps": int(model.num_timesteps), "n_updates": int(model._n_updates),
           "total_timesteps": int(model._total_timesteps), "num_timesteps_at_start": int(model._num_timesteps_at_start),
           "progress_remaining": float(model._current_progress_remaining), "episode_num": int(model._episode_num),
           "has_last_obs": has_obs, "action_space_rng": generator_state(model.action_space._np_random),
           "ep_info_buffer": _plain_list(model.ep_info_buffer), "ep_success_buffer": _plain_list(model.ep_success_buffer)}
    arrays = {**prefixed("rng.", rng_arrays), **prefixed("vecnormalize.", vecnormalize_arrays(venv)),
              **prefixed("env.", env_arrays)}
    if has_obs:
        arrays["sb3.last_obs"] = np.asarray(model._last_obs).copy()
        arrays["sb3.last_episode_starts"] = np.asarray(model._last_episode_starts).copy()
    meta = {"format": FORMAT, "sb3": sb3, "rng": rng_meta, "env": env_meta, "monitor": dict(monitor),
            "hyperparams": json.loads(json.dumps(hp, default=str))}
    tensors = {"policy": model.policy.state_dict(), "optimizer": model.policy.optimizer.state_dict(),
               "torch_rng": torch_rng}
    return meta, arrays, tensors


def _plain_list(buf: Any) -> list[Any]:
    return [] if buf is None else json.loads(json.dumps(list(buf), default=float))


def restore(ckpt: Checkpoint, model: Any, venv: Any) -> None:
    """Load a checkpoint into a fresh ``model`` (:func:`agents.ppo.new_model` with the phase's
    hyperparameters) and its ``venv``: weights, optimiser, normaliser, envs, SB3's counters and
    last observation, and the generators (last, after everything that draws from them was built).
    ValueError naming the file that does not fit."""
    from collections import deque

    pt, npz, js = (str(ckpt.paths[s]) for s in PART_SUFFIXES)
    tensors = ckpt.tensors or {}
    try:
        model.policy.load_state_dict(tensors["policy"])
        model.policy.optimizer.load_state_dict(tensors["optimizer"])
    except (KeyError, RuntimeError, ValueError, TypeError) as e:
        raise damaged(pt, f"the weights do not fit this phase's policy ({one_line(e, ERROR_CHARS)})") from None
    arrays, meta = ckpt.arrays, ckpt.meta
    try:
        sb3 = meta["sb3"]
        set_vecnormalize_arrays(venv, unprefixed("vecnormalize.", arrays), npz)
        set_vec_env_state(venv.venv, (meta["env"], unprefixed("env.", arrays)), npz)
        if sb3["has_last_obs"]:
            live = {"sb3.last_obs": np.zeros((venv.num_envs, *venv.observation_space.shape), np.float32),
                    "sb3.last_episode_starts": np.zeros(venv.num_envs, np.bool_)}
            check_arrays(live, {k: arrays.get(k, np.zeros(0)) for k in live}, npz, "SB3 state")
            model._last_obs = arrays["sb3.last_obs"].copy()
            model._last_episode_starts = arrays["sb3.last_episode_starts"].copy()
        model.num_timesteps = int(sb3["num_timesteps"])
        model._n_updates = int(sb3["n_updates"])
        model._total_timesteps = int(sb3["total_timesteps"])
        model._num_timesteps_at_start = int(sb3["num_timesteps_at_start"])
        model._current_progress_remaining = float(sb3["progress_remaining"])
        model._episode_num = int(sb3["episode_num"])
        model.ep_info_buffer = deque(sb3["ep_info_buffer"], maxlen=model._stats_window_size)
        model.ep_success_buffer = deque(sb3["ep_success_buffer"], maxlen=model._stats_window_size)
        model.action_space._np_random = generator_from_state(sb3["action_space_rng"], js)
    except (KeyError, TypeError) as e:
        raise damaged(js, f"incomplete SB3 state ({e!r})") from None
    set_rng_state(meta["rng"], unprefixed("rng.", arrays), tensors.get("torch_rng"), js)


# --------------------------------------------------------------------------- files
def _torch_bytes(tensors: Mapping[str, Any]) -> bytes:
    import torch

    buf = io.BytesIO()
    torch.save(dict(tensors), buf)
    return buf.getvalue()


def model_files(out_dir: Path, model: Any, venv: Any, prefix: str = "") -> list[tuple[Path, Any]]:
    """``<prefix>model.zip`` (SB3's), ``<prefix>vecnormalize.pkl`` (SB3's) and
    ``<prefix>vecnormalize.npz`` (the same statistics without pickle), as write_together items."""
    return [(out_dir / f"{prefix}model.zip", lambda tmp: model.save(str(tmp))),
            (out_dir / f"{prefix}vecnormalize.pkl", lambda tmp: venv.save(str(tmp))),
            (out_dir / f"{prefix}vecnormalize.npz", npz_bytes(vecnormalize_arrays(venv)))]


def save_model(out_dir: Path, model: Any, venv: Any, prefix: str = "") -> None:
    """:func:`model_files`, written together (``best_`` for the reported model)."""
    write_together(model_files(out_dir, model, venv, prefix))


def save_checkpoint(out_dir: Path, model: Any, venv: Any, mon: TrainingMonitor, extra: Mapping[str, Any],
                    hp: Mapping[str, Any]) -> None:
    """Write the next generation (see the module docstring), the user files and the curve, then
    ``progress.json`` (``extra`` + ``env_steps``, ``wall_s`` and the generation), all in one
    :func:`slip_env.files.write_together`; then remove older generations."""
    out_dir.mkdir(parents=True, exist_ok=True)
    ck_dir = out_dir / CHECKPOINT_DIR
    ck_dir.mkdir(exist_ok=True)
    prev = load_progress(out_dir)
    generation = int(((prev or {}).get("checkpoint") or {}).get("generation", 0)) + 1
    meta, arrays, tensors = capture(model, venv, mon.state(), hp)
    parts = {".pt": _torch_bytes(tensors), ".npz": npz_bytes(arrays),
             ".json": (json.dumps(meta, indent=1) + "\n").encode()}
    record = {**extra, "env_steps": mon.steps_done, "wall_s": meta["monitor"]["wall_s"], "format": FORMAT,
              "checkpoint": {"generation": generation,
                             "files": {part_name(generation, s): _sha256(b) for s, b in parts.items()}}}
    files: list[tuple[Path, Any]] = [(ck_dir / part_name(generation, s), b) for s, b in parts.items()]
    files += model_files(out_dir, model, venv)
    files += curve_files(out_dir, mon.curve)
    files.append((out_dir / "progress.json", json.dumps(record, indent=1) + "\n"))
    write_together(files)
    remove_stale(out_dir, record)


def remove_stale(out_dir: Path, progress: Mapping[str, Any] | None = None) -> None:
    """Remove what an interrupted write left: temporary files, and checkpoint files of any
    generation other than the one ``progress`` (default: ``progress.json``) names."""
    keep = set(((progress if progress is not None else (load_progress(out_dir) or {})).get("checkpoint") or {})
               .get("files", {}))
    for d in (out_dir, out_dir / CHECKPOINT_DIR):
        if not d.is_dir():
            continue
        for p in d.iterdir():
            if p.is_file() and (is_temp(p) or (d.name == CHECKPOINT_DIR and p.name not in keep)):
                p.unlink()


def load_progress(out_dir: Path) -> dict[str, Any] | None:
    """``progress.json`` of a phase (None if there is none); ValueError naming it if unreadable."""
    path = out_dir / "progress.json"
    if not path.is_file():
        return None
    data = _read_bytes(path)
    try:
        doc = json.loads(data.decode())
    except (ValueError, UnicodeDecodeError) as e:
        raise damaged(path, f"not valid JSON ({one_line(e, ERROR_CHARS)})") from None
    if not isinstance(doc, dict):
        raise damaged(path, "not a JSON object")
    return doc


def read_checkpoint(out_dir: Path, *, tensors: bool = True, device: str = "cpu") -> Checkpoint | None:
    """The generation ``progress.json`` names, verified (each file's SHA-256) and parsed without
    pickle; None if the phase has no checkpoint yet. A finished phase written by an older version
    (no generation) is read from its ``evaluations.json``; an unfinished one cannot be resumed.
    ValueError naming the first missing or damaged file."""
    progress = load_progress(out_dir)
    if progress is None:
        return None
    ppath = out_dir / "progress.json"
    record = progress.get("checkpoint")
    if record is None:
        return _legacy(out_dir, progress)
    try:
        generation = int(record["generation"])
        digests = dict(record["files"])
    except (KeyError, TypeError, ValueError):
        raise damaged(ppath, "no valid checkpoint record") from None
    expected = {part_name(generation, s) for s in PART_SUFFIXES}
    if set(digests) != expected:
        raise damaged(ppath, f"its checkpoint record names {sorted(digests)}, expected {sorted(expected)}")
    paths = {s: out_dir / CHECKPOINT_DIR / part_name(generation, s) for s in PART_SUFFIXES}
    data: dict[str, bytes] = {}
    for s, p in paths.items():
        if not p.is_file():
            raise ValueError(f"missing checkpoint file {str(p)!r} (named by {str(ppath)!r})")
        data[s] = _read_bytes(p)
        if _sha256(data[s]) != digests[p.name]:
            raise damaged(p, "its SHA-256 differs from the one progress.json recorded (truncated or changed)")
    try:
        meta = json.loads(data[".json"])
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise ValueError(f"format {meta.get('format') if isinstance(meta, dict) else None!r}, expected {FORMAT}")
    except (ValueError, UnicodeDecodeError) as e:
        raise damaged(paths[".json"], one_line(e, ERROR_CHARS)) from None
    arrays = read_npz(data[".npz"], paths[".npz"])
    loaded = _read_tensors(data[".pt"], paths[".pt"], device) if tensors else None
    return Checkpoint(progress=progress, meta=meta, arrays=arrays, tensors=loaded, paths=paths)


def _read_tensors(data: bytes, path: Path, device: str) -> dict[str, Any]:
    import torch

    try:
        out = torch.load(io.BytesIO(data), map_location=device, weights_only=True)
    except Exception as e:  # weights_only refusals (pickled code), truncation, bad zip: all unusable
        raise damaged(path, f"not a PyTorch file of weights ({type(e).__name__}: {one_line(e, ERROR_CHARS)})") from None
    if not isinstance(out, dict) or not {"policy", "optimizer", "torch_rng"} <= set(out):
        raise damaged(path, "expected the policy, optimizer and torch_rng entries")
    return out


def _legacy(out_dir: Path, progress: dict[str, Any]) -> Checkpoint:
    """A phase checkpointed by an older version: usable only if finished (its curve is JSON)."""
    ppath = out_dir / "progress.json"
    if not progress.get("done"):
        raise damaged(ppath, "written by an older version whose unfinished phases resume only through pickle; "
                             "start a new run")
    epath = out_dir / "evaluations.json"
    try:
        curve = json.loads(_read_bytes(epath).decode())
        if not isinstance(curve, list) or not curve:
            raise ValueError("no evaluations")
    except (OSError, ValueError, UnicodeDecodeError) as e:
        raise damaged(epath, one_line(e, ERROR_CHARS)) from None
    steps = int(progress.get("env_steps", curve[-1]["env_steps"]))
    monitor = TrainingMonitor.legacy_state(curve, steps, float(progress.get("wall_s", 0.0)))
    return Checkpoint(progress=progress, meta={"monitor": monitor}, arrays={}, tensors=None, paths={})


# --------------------------------------------------------------------------- checks of the files for users
USER_FILES = ("model.zip", "vecnormalize.pkl", "vecnormalize.npz", "best_model.zip", "best_vecnormalize.pkl",
              "best_vecnormalize.npz", "evaluations.json")
"""The files of a checkpointed phase that users load (a resume checks them, it reads none back)."""


def check_user_files(out_dir: Path, legacy: bool = False) -> None:
    """ValueError naming the first missing or damaged file of :data:`USER_FILES` (an older
    version's checkpoint, ``legacy``, has no ``.npz`` files), checked without unpickling: zip
    archives by their members and CRCs, npz files by reading their arrays, pickles by walking
    their opcodes (never executing them), the curve as JSON."""
    checks = {".zip": _check_zip, ".npz": _check_npz, ".pkl": _check_pickle, ".json": check_json_file}
    for name in USER_FILES:
        path = out_dir / name
        if legacy and path.suffix == ".npz":
            continue
        if not path.is_file():
            raise ValueError(f"missing checkpoint file {str(path)!r}")
        checks[path.suffix](path)


def check_json_file(path: Path) -> None:
    """A checkpoint's JSON file read bounded (:func:`_read_bytes`) and parsed; ValueError naming the
    file otherwise."""
    data = _read_bytes(path)
    try:
        json.loads(data.decode())
    except (ValueError, UnicodeDecodeError) as e:
        raise damaged(path, f"not valid JSON ({one_line(e, ERROR_CHARS)})") from None


SB3_ZIP_MEMBERS = ("data", "policy.pth", "policy.optimizer.pth", "pytorch_variables.pth")
"""Members every SB3 ``model.zip`` has (a truncated one can still open as the torch archive
stored inside it, so the names are checked too)."""


MEMBER_MAX_BYTES = 100 * 1024 * 1024
"""Largest member of a model archive that is unpacked (100 MB)."""


def _check_zip(path: Path) -> bytes:
    """The bytes of an SB3 model archive (bounded, :func:`_read_bytes`) after checking its members
    and their CRCs; ValueError naming the file otherwise."""
    raw = _read_bytes(path)
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            names = set(z.namelist())
            big = [i.filename for i in z.infolist() if i.file_size > MEMBER_MAX_BYTES]
            bad = None if big else z.testzip()  # (testzip unpacks every member)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as e:
        raise damaged(path, f"not a whole zip archive ({one_line(e, ERROR_CHARS)})") from None
    if big:
        raise damaged(path, f"member {big[0]!r} unpacks to more than {MEMBER_MAX_BYTES >> 20} MB")
    missing = [m for m in SB3_ZIP_MEMBERS if m not in names]
    if missing:
        raise damaged(path, f"not a whole SB3 model archive (no {', '.join(missing)})")
    if bad is not None:
        raise damaged(path, f"member {bad!r} fails its CRC check")
    return raw


def _check_npz(path: Path) -> None:
    arrays = read_npz(_read_bytes(path), path)
    if "ret_rms.mean" not in arrays:
        raise damaged(path, "not a file of VecNormalize statistics (no ret_rms.mean)")


def _check_pickle(path: Path) -> None:
    data = _read_bytes(path)
    try:
        for _ in pickletools.genops(data):
            pass
    except Exception as e:  # truncated or not a pickle: genops only parses, it never executes
        raise damaged(path, f"not a whole pickle ({type(e).__name__}: {one_line(e, ERROR_CHARS)})") from None
