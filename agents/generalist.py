"""The generalist: one PPO policy, trained on the runner population, that tunes a runner it has
never seen in a single run of SlipRun-v1.

Training (:func:`train_generalist`, ``python train.py --population``): PPO (Stable-Baselines3)
from scratch, step mode, on ``SlipRun-v1`` with ``participant="population"`` (a new training
runner of :mod:`slip_env.population` at every reset, one per sub-env) and ``init_noise=1``, with
the ``SlipRun-v1-population`` entry of ``agents/hyperparams/ppo.yml``. It is one phase of
:mod:`agents.ppo` (:func:`agents.ppo.run_phase`): the same checkpoints, resume and monitor. Its
evaluation, the score its best model is kept by, is the validation set :data:`VALIDATION`
(training-split runners, never a test runner): :func:`validation_row`.

The shipped policy (:data:`SHIPPED_DIR`, ``agents/models/generalist/``) is the trained policy
exported by :func:`export_policy`: ``policy.npz`` (the actor's weights and the observation
statistics, plain arrays) and ``policy.json`` (the command, the config, the hyperparameters and
the training's validation result). :class:`GeneralistPolicy` runs it with numpy alone (no pickle,
no torch): the deterministic action of SB3's ``MlpPolicy`` (tanh MLP, the Gaussian's mean, clipped
to the action box) on the normalised observation.
"""

from __future__ import annotations

import functools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from slip_env.files import write_together

ENTRY = "SlipRun-v1-population"
"""The hyperparameter entry of the generalist in ``agents/hyperparams/ppo.yml``."""

ENTRIES = {"paper": ENTRY, "adult": "SlipRun-v1-adult", "mixed": "SlipRun-v1-mixed"}
"""The hyperparameter entry of each population's generalist (``train.py --population
--population-name NAME``)."""

ENV_ID = "SlipRun-v1"

VALIDATION = {"start": 0, "n": 32, "seed": 0, "init_noise": 1.0}
"""Training-split runners 0..31 at init_noise 1 (row i seeded with seed + i): the set training
keeps its best model by. The test split is never seen in training."""

SHIPPED_DIR = Path(__file__).resolve().parent / "models" / "generalist"
"""Where the shipped generalist lives (``policy.npz``, ``policy.json``)."""

RUNNER_KWARGS = ("participant", "init_noise", "population")
"""Training env settings that say which runners to draw, not how to run one: left out when the
policy runs a given runner."""

ADULT_DIR = Path(__file__).resolve().parent / "models" / "generalist_adult"
"""The generalist trained on the adult population (``python train.py --population
--population-name adult``; docs/TUNING.md): not the default, since it is worse than the shipped
one on the paper's population; ``python -m agents.tune --policy`` this directory to use it."""

HIDDEN_PREFIX = "mlp_extractor.policy_net."
"""SB3 ``MlpPolicy``'s actor layers (``<prefix><i>``, tanh after each); then ``action_net``."""


def actor_layers(weights: Mapping[str, Any]) -> list[str]:
    """The deterministic action's linear layers of an SB3 ``MlpPolicy`` state dict, in order: the
    actor's hidden layers (whatever ``net_arch``), then ``action_net``."""
    idx = sorted({int(k[len(HIDDEN_PREFIX):].split(".")[0]) for k in weights
                  if k.startswith(HIDDEN_PREFIX) and k.endswith(".weight")})
    return [f"{HIDDEN_PREFIX}{i}" for i in idx] + ["action_net"]


# --------------------------------------------------------------------------- evaluation on a set of runners
@dataclass(frozen=True)
class SetResult:
    """A policy on a set of runners: how many met the target (one run each), fell, and the time
    to target of those that met it (median, 90th percentile, max; None if none did)."""

    n: int
    met: int
    falls: int
    time_median_s: float | None
    time_p90_s: float | None
    time_max_s: float | None
    steps: int

    @property
    def success_rate(self) -> float:
        return self.met / self.n

    def as_dict(self) -> dict[str, Any]:
        return {"n": self.n, "met": self.met, "falls": self.falls, "success_rate": self.success_rate,
                "time_median_s": self.time_median_s, "time_p90_s": self.time_p90_s,
                "time_max_s": self.time_max_s, "steps": self.steps}


def met_in_run(ev: Any) -> bool:
    """One run of a runner met its target: no fall, the steady window within the target
    (:func:`slip_env.measure.meets_target`) and a time to target (every stride from then on within
    the stride tolerance)."""
    ep = ev.episodes[0]
    return bool(ev.meets_target and ep.time_to_target_s is not None)


def summarize(evals: Sequence[Any]) -> SetResult:
    """:class:`SetResult` of one-episode evaluations (:func:`agents.evaluate.evaluate_runners`)."""
    met = [e for e in evals if met_in_run(e)]
    times = np.array([e.episodes[0].time_to_target_s for e in met], dtype=np.float64)

    def q(p: float) -> float | None:
        return None if len(times) == 0 else float(np.percentile(times, p))

    return SetResult(n=len(evals), met=len(met), falls=sum(e.n_falls for e in evals), time_median_s=q(50),
                     time_p90_s=q(90), time_max_s=None if len(times) == 0 else float(times.max()),
                     steps=int(sum(e.episodes[0].steps for e in evals)))


def validation_runners(population: str = "paper") -> list[Any]:
    """The runners of :data:`VALIDATION` (training split); for ``"adult"`` the 32 training runners
    after the bank the env draws from (``ADULT_TRAIN_BANK ..``), so never trained on; for
    ``"mixed"`` the first half of each."""
    from slip_env.population import ADULT_TRAIN_BANK, train_runners

    if population == "paper":
        return train_runners(VALIDATION["n"], start=VALIDATION["start"])
    if population == "mixed":  # half of each: the paper's first 16, the adult's first 16
        half = VALIDATION["n"] // 2
        return (train_runners(half, start=VALIDATION["start"])
                + train_runners(VALIDATION["n"] - half, start=ADULT_TRAIN_BANK, population="adult"))
    return train_runners(VALIDATION["n"], start=ADULT_TRAIN_BANK, population=population)


def validation_row(policy: Any, hp: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The training monitor's evaluation of the generalist: :data:`VALIDATION`'s runners, one
    deterministic run each, as an evaluation-curve row. ``window_reward`` (the score the best
    model is kept by) is the share that met the target minus 0.001 x their median time to target
    in seconds (fewer seconds break ties); ``meets_target``: all of them met it."""
    from .evaluate import evaluate_runners

    all_kw = dict((hp or {}).get("env_kwargs") or {})
    env_kw = {k: v for k, v in all_kw.items() if k not in RUNNER_KWARGS}
    evals = evaluate_runners(policy, validation_runners(all_kw.get("population", "paper")), seed=VALIDATION["seed"],
                             init_noise=VALIDATION["init_noise"], env_id=ENV_ID, **env_kw)
    r = summarize(evals)
    score = r.success_rate - 0.001 * (r.time_median_s if r.time_median_s is not None else 60.0)
    errs = [e.stride_error_m for e in evals if e.n_falls == 0]
    return {"status": "ok", "steps": r.steps, "return": float(np.mean([e.mean_return for e in evals])),
            "window_reward": score, "n_window": 0, "success_rate": r.success_rate, "met": r.met,
            "falls": r.falls, "time_median_s": r.time_median_s, "time_p90_s": r.time_p90_s,
            "stride_error_m": float(np.median(np.abs(errs))) if errs else math.nan,
            "meets_target": r.met == r.n}


# --------------------------------------------------------------------------- training
def generalist_hyperparams(path: str | Path | None = None, population: str = "paper") -> dict[str, Any]:
    """The ``SlipRun-v1-population`` entry (a copy); :data:`ENTRIES` ``[population]``."""
    from .ppo.hyperparams import YAML_PATH, load_hyperparams

    entry = ENTRIES[population]
    entries = load_hyperparams(YAML_PATH if path is None else path)
    if entry not in entries:
        raise ValueError(f"{path or YAML_PATH} has no {entry} entry")
    return dict(entries[entry])


def generalist_phase(run_dir: str | Path, *, seed: int = 0, timesteps: int | None = None, eval_freq: int = 100_000,
                     hp: Mapping[str, Any] | None = None, progress: bool = True, torch_threads: int | None = 1) -> Any:
    """The :class:`agents.ppo.Phase` of the generalist in ``run_dir/generalist``."""
    from .ppo.learn import Phase, budget_steps

    hp = generalist_hyperparams() if hp is None else dict(hp)
    return Phase(name="generalist", participant="population", decision="step", out_dir=Path(run_dir) / "generalist",
                 seed=seed, hp=hp, budget_steps=budget_steps(hp, timesteps), eval_freq=eval_freq, progress=progress,
                 torch_threads=torch_threads, evaluation=validation_row)


def train_generalist(run_dir: str | Path, **kwargs: Any) -> Any:
    """Train (or resume) the generalist in ``run_dir/generalist`` (:func:`generalist_phase`'s
    arguments); returns the :class:`agents.ppo.PhaseResult`."""
    from .ppo.learn import run_phase

    return run_phase(generalist_phase(run_dir, **kwargs))


# --------------------------------------------------------------------------- the exported policy
def export_policy(phase_dir: str | Path, out_dir: str | Path, record: Mapping[str, Any]) -> list[Path]:
    """Write the phase's best policy as ``out_dir/policy.npz`` (actor weights ``<layer>.weight`` /
    ``.bias`` of :func:`actor_layers`, their names ``layers``, ``obs_mean``, ``obs_var``, ``clip_obs``, ``epsilon``) and
    ``out_dir/policy.json`` (``record``: command, config, result), together. Read without pickle."""
    from .ppo.checkpoint import _read_bytes, model_weights, npz_bytes, read_npz

    phase_dir = Path(phase_dir)
    kwargs = str((record.get("config") or {}).get("hyperparams", {}).get("policy_kwargs", ""))
    if "activation_fn" in kwargs:
        raise ValueError("export_policy runs the actor with tanh (SB3's MlpPolicy default); "
                         f"got policy_kwargs {kwargs!r}")
    weights = model_weights(phase_dir / "best_model.zip")
    layers = actor_layers(weights)
    stats = read_npz(_read_bytes(phase_dir / "best_vecnormalize.npz"), phase_dir / "best_vecnormalize.npz")
    arrays: dict[str, np.ndarray] = {}
    arrays["layers"] = np.array(layers)  # (a unicode array: read without pickle)
    for layer in layers:
        for part in ("weight", "bias"):
            arrays[f"{layer}.{part}"] = weights[f"{layer}.{part}"].detach().cpu().numpy().astype(np.float32)
    arrays["obs_mean"] = stats["obs_rms.mean"].astype(np.float64)
    arrays["obs_var"] = stats["obs_rms.var"].astype(np.float64)
    arrays["clip_obs"] = np.asarray(float(stats["clip_obs"]))
    arrays["epsilon"] = np.asarray(float(stats["epsilon"]))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from slip_env.files import json_text

    return write_together([(out / "policy.npz", npz_bytes(arrays)), (out / "policy.json", json_text(dict(record)))])


POLICY_NPZ_MAX_BYTES = 100 * 1024 * 1024
"""Largest policy.npz read (100 MB; the shipped one is 30 kB)."""

POLICY_JSON_MAX_BYTES = 1024 * 1024
"""Largest policy.json read (1 MB)."""

OBS_DIM, ACT_DIM = 19, 4
"""SlipRun-v1's observation and action sizes (the exported actor maps one to the other)."""

RUN_SET_ENV_KWARGS = ("target_stride_m", "target_cadence_hz", "seed", "render_mode")
"""Env arguments a policy file may not carry: the runner's targets and the run's seed come from the
run (``agents.tune`` prints the targets it uses), never from the policy."""


def check_record(record: Any, path: Path) -> dict[str, Any]:
    """policy.json's record: an object with ``env_id`` SlipRun-v1 and ``env_kwargs``, an object of
    SlipRun-v1 arguments the env accepts and none of :data:`RUN_SET_ENV_KWARGS`; ValueError naming
    the file and the entry otherwise."""
    where = f"--policy: {str(path)!r}"
    if not isinstance(record, dict):
        raise ValueError(f"{where} must hold a JSON object (command, config, env_id, env_kwargs, ...), "
                         f"got a JSON {type(record).__name__}")
    missing = [k for k in ("env_id", "env_kwargs") if k not in record]
    if missing:
        raise ValueError(f"{where} lacks {', '.join(missing)} (not a policy written by train.py --population)")
    if record["env_id"] != ENV_ID:
        raise ValueError(f"{where}: env_id must be {ENV_ID!r}, got {record['env_id']!r}")
    kw = record["env_kwargs"]
    if not isinstance(kw, dict):
        raise ValueError(f"{where}: env_kwargs must be an object of {ENV_ID} arguments, got {kw!r}")
    owned = [k for k in kw if k in RUN_SET_ENV_KWARGS]
    if owned:
        raise ValueError(f"{where}: env_kwargs.{owned[0]} is set by the run (the runner's targets, --seed), "
                         "not by the policy")
    from slip_env.population import POPULATIONS

    population = kw.get("population", "paper")
    if population not in POPULATIONS:
        raise ValueError(f"{where}: env_kwargs.population must be one of {', '.join(POPULATIONS)}, got {population!r}")
    noise = kw.get("init_noise", 0.0)
    if isinstance(noise, bool) or not isinstance(noise, (int, float)) or not 0.0 <= noise <= 1.0:
        raise ValueError(f"{where}: env_kwargs.init_noise must be a number in [0, 1], got {noise!r}")
    try:
        _check_env_kwargs(json.dumps({k: v for k, v in kw.items() if k not in RUNNER_KWARGS}, sort_keys=True))
    except ValueError as e:
        raise ValueError(f"{where}: {str(e).removeprefix('hyperparameter step.')}") from None
    return record


@functools.lru_cache(maxsize=16)
def _check_env_kwargs(kw_json: str) -> None:
    """The settings every run of the policy uses (its ``env_kwargs`` but the runner's, JSON text),
    checked as :func:`agents.ppo.hyperparams.check_env_kwargs` checks a SlipRun-v1 phase's (an env
    built on P1, nothing simulated), once per distinct value: a policy's distilled rounds carry its
    own. (Built on a drawn runner instead, the check would draw one, which takes longer than a run.)"""
    from .ppo.hyperparams import check_env_kwargs

    check_env_kwargs("step", json.loads(kw_json))


def check_arrays(a: Mapping[str, np.ndarray], path: Path) -> tuple[list[tuple[np.ndarray, np.ndarray]], np.ndarray,
                                                                    np.ndarray, float, float]:
    """policy.npz's arrays, checked: the layer names, each layer's weight (out, in) and bias (out,)
    chaining from the 19 observations to the 4 actions, ``obs_mean`` and ``obs_var`` of shape (19,)
    (the variances >= 0), ``clip_obs`` and ``epsilon`` scalars > 0; all finite numbers. Returns
    (layers, obs_mean, obs_var, clip_obs, epsilon); ValueError naming the file and the array."""
    where = f"--policy: {str(path)!r}"
    names = a.get("layers")
    if names is None or names.ndim != 1 or names.dtype.kind != "U" or len(names) == 0:
        raise ValueError(f"{where}: 'layers' must be a list of layer names")
    layers_ = [str(x) for x in names]
    need = [f"{layer}.{p}" for layer in layers_ for p in ("weight", "bias")] + ["obs_mean", "obs_var", "clip_obs", "epsilon"]
    missing = [k for k in need if k not in a]
    if missing:
        raise ValueError(f"{where} lacks {', '.join(missing)}")

    def numeric(key: str, shape: tuple[int, ...]) -> np.ndarray:
        x = a[key]
        if x.dtype.kind not in "iuf" or x.shape != shape or not np.isfinite(x).all():
            raise ValueError(f"{where}: {key} must be finite numbers of shape {shape}, got {x.dtype} {x.shape}")
        return x.astype(np.float64)

    layers: list[tuple[np.ndarray, np.ndarray]] = []
    n_in = OBS_DIM
    for k, layer in enumerate(layers_):
        wkey = f"{layer}.weight"
        shp = a[wkey].shape
        n_out = ACT_DIM if k == len(layers_) - 1 else (shp[0] if len(shp) == 2 else -1)
        if n_out < 1:
            raise ValueError(f"{where}: {wkey} must be a matrix (out, {n_in}), got shape {shp}")
        layers.append((numeric(wkey, (n_out, n_in)), numeric(f"{layer}.bias", (n_out,))))
        n_in = n_out
    mean, var = numeric("obs_mean", (OBS_DIM,)), numeric("obs_var", (OBS_DIM,))
    if (var < 0).any():
        raise ValueError(f"{where}: obs_var must be >= 0")
    clip, eps = numeric("clip_obs", ()), numeric("epsilon", ())
    if not (clip > 0 and eps > 0):
        raise ValueError(f"{where}: clip_obs and epsilon must be > 0, got {float(clip)}, {float(eps)}")
    return layers, mean, var, float(clip), float(eps)


class GeneralistPolicy:
    """The exported generalist (:func:`export_policy`) with SB3's ``predict``: observations (19,)
    or (n, 19) of SlipRun-v1 -> deterministic actions (4,) or (n, 4), numpy only.

    ``path``: a directory with ``policy.npz`` and ``policy.json`` (default: the shipped one,
    :data:`SHIPPED_DIR`). ValueError naming the file if it is missing or not such a policy.
    ``env_kwargs``: the SlipRun-v1 settings it was trained with (``policy.json``), which every run
    of it must use (:func:`run_generalist`)."""

    env_id = "SlipRun-v1"
    """The env it acts on (:func:`agents.evaluate.evaluate_policy` reads this)."""

    def __init__(self, path: str | Path | None = None):
        import io

        from slip_env.files import read_input_file, read_input_json

        if path is not None and not str(path):
            raise ValueError("--policy: give a generalist directory (policy.npz, policy.json), not an empty name")
        d = SHIPPED_DIR if path is None else Path(path)
        npz, js = d / "policy.npz", d / "policy.json"
        for f in (npz, js):
            if not os.path.lexists(f):
                raise ValueError(f"--policy: {str(f)!r} does not exist (a generalist directory holds policy.npz "
                                 f"and policy.json)")
        raw = read_input_file(npz, "--policy", POLICY_NPZ_MAX_BYTES)
        record = read_input_json(js, "--policy", POLICY_JSON_MAX_BYTES)
        try:
            with np.load(io.BytesIO(raw), allow_pickle=False) as z:
                a = {k: z[k] for k in z.files}
        except Exception as e:  # noqa: BLE001 (zip and format errors alike: the file cannot be used)
            why = (f"{type(e).__name__}: {e}" if "allow_pickle" not in str(e) else
                   "it holds pickled objects, which are never loaded: a policy is plain arrays")
            raise ValueError(f"--policy: {str(npz)!r} is not a generalist policy ({why})") from None
        self.record = check_record(record, js)
        self.layers, self.obs_mean, self.obs_var, self.clip_obs, self.epsilon = check_arrays(a, npz)
        self.layer_names: list[str] = [str(x) for x in a["layers"]]
        """The actor's layer names, in order (policy.npz's ``layers``)."""
        self.path = d
        kw = self.record["env_kwargs"]
        self.env_kwargs: dict[str, Any] = {k: v for k, v in kw.items() if k not in RUNNER_KWARGS}
        """The env settings it was trained with (e.g. ``action_increment``), to run it with."""
        self.population: str = str(dict(kw or {}).get("population", "paper"))
        """The population it was trained on (``"paper"`` unless its policy.json says otherwise)."""

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """VecNormalize's observation transform with the saved statistics."""
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon), -self.clip_obs, self.clip_obs)

    def actions(self, obs: Any) -> np.ndarray:
        x = self.normalize(np.asarray(obs, dtype=np.float64))
        *hidden, (w_out, b_out) = self.layers
        for w, b in hidden:
            x = np.tanh(x @ w.T + b)
        return np.clip(x @ w_out.T + b_out, -1.0, 1.0).astype(np.float32)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation)
        return (self.actions(obs[None])[0] if obs.ndim == 1 else self.actions(obs)), None

    def __repr__(self) -> str:
        return f"GeneralistPolicy({str(self.path)!r})"


class StackedPolicies:
    """Exported generalists of equal layer shapes evaluated in one pass: ``actions(obs)`` of
    ``len(policies)`` equal blocks of rows, block b by policy b (what each policy's
    :meth:`GeneralistPolicy.actions` gives on its block, computed as batched products)."""

    def __init__(self, policies: Sequence[GeneralistPolicy]):
        shapes = {tuple(w.shape for w, _ in p.layers) for p in policies}
        if len(shapes) != 1:
            raise ValueError("stacked policies must have the same layer shapes")
        self.n = len(policies)
        self.mean = np.stack([p.obs_mean for p in policies])[:, None, :]
        self.scale = np.sqrt(np.stack([p.obs_var + p.epsilon for p in policies]))[:, None, :]
        self.clip = np.array([p.clip_obs for p in policies])[:, None, None]
        # (float32 weights widened once: exact, so the products are those of GeneralistPolicy.actions)
        self.layers = [(np.ascontiguousarray(np.stack([p.layers[i][0] for p in policies]).transpose(0, 2, 1),
                                             dtype=np.float64),
                        np.stack([p.layers[i][1] for p in policies]).astype(np.float64)[:, None, :])
                       for i in range(len(policies[0].layers))]

    def actions(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float64).reshape(self.n, -1, obs.shape[-1])
        x = np.minimum(np.maximum((x - self.mean) / self.scale, -self.clip), self.clip)
        *hidden, (w_out, b_out) = self.layers
        for w, b in hidden:
            x = np.tanh(np.matmul(x, w) + b)
        out = np.minimum(np.maximum(np.matmul(x, w_out) + b_out, -1.0), 1.0).astype(np.float32)
        return out.reshape(-1, out.shape[-1])


class _PerRow:
    """A fixed action per row (SB3-style predict)."""

    def __init__(self, actions: np.ndarray):
        self.actions = actions.astype(np.float32)

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        return self.actions.copy(), None


def runnable_starts(runners: Sequence[Any], init_noise: float, seed: int = 0) -> np.ndarray:
    """Per runner (row i seeded with seed + i, the start a benchmark's run i has at ``init_noise``):
    whether some constant strategy runs its 60 s from that start without a fall: any of 81 (each
    weight in {0, 1, 2}, E_ref in {E* - 40, E*, E* + 40} J; SlipRun-v0, the strategy applied from
    the first step). From a start none runs, the model falls within a few steps, before any tactic
    can act: a fall there is the model's, and benchmarks report such starts apart."""
    import itertools

    from slip_env.env.core import EnvSettingsV1, RewardSpecV1, RunnerConfig
    from slip_env.strategy import E_REF_SPAN_J, action_from_energy, clip_action

    from .evaluate import evaluate_runners

    runners = list(runners)
    e_star = np.array([RunnerConfig.build(p, EnvSettingsV1(), RewardSpecV1(), 1).e_ref_j for p in runners])
    e_min = np.array([p.e_min_j for p in runners])
    ok = np.zeros(len(runners), dtype=bool)
    for w in itertools.product((-1.0, 0.0, 1.0), repeat=3):
        for de in (-40.0, 0.0, 40.0):
            a3 = np.array([clip_action(action_from_energy(e + de, lo, E_REF_SPAN_J)) for e, lo in zip(e_star, e_min)])
            acts = np.column_stack([np.tile(w, (len(runners), 1)), a3])
            evals = evaluate_runners(_PerRow(acts), runners, seed=seed, init_noise=init_noise, env_id="SlipRun-v0")
            ok |= np.array([e.n_falls == 0 for e in evals])
    return ok


def run_generalist(policy: "GeneralistPolicy", participants: Sequence[Any], *, seed: int = 0,
                   init_noise: float = 0.0, lookahead: Any = None) -> list[Any]:
    """One deterministic run of SlipRun-v1 per runner with the generalist, in the env settings it
    was trained with (:attr:`GeneralistPolicy.env_kwargs`); row i seeded with seed + i.
    ``lookahead``: an :class:`agents.lookahead.LookaheadFilter` of ``policy`` (its
    ``strides_simulated`` then holds each row's look-ahead cost), or None (the policy alone)."""
    from .evaluate import evaluate_runners

    if lookahead is not None and lookahead.model is not policy:
        raise ValueError("run_generalist: the look-ahead filter must be of the policy that runs")
    return evaluate_runners(policy, list(participants), seed=seed, init_noise=init_noise, env_id=ENV_ID,
                            action_filter=lookahead, **policy.env_kwargs)


__all__ = ["StackedPolicies", "ADULT_DIR", "ENTRY", "ENTRIES", "RUNNER_KWARGS", "runnable_starts", "run_generalist", "VALIDATION", "SHIPPED_DIR", "SetResult", "GeneralistPolicy", "met_in_run", "summarize",
           "validation_row", "generalist_phase", "train_generalist", "export_policy"]
