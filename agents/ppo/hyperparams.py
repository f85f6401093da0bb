"""PPO hyperparameters: read from ``agents/hyperparams/ppo.yml`` (RL Zoo's format), overridden
with ``key:value`` items, and turned into Stable-Baselines3 arguments.

An entry is RL Zoo's dict for one env id: SB3 ``PPO`` arguments (``n_steps``, ``batch_size``,
``learning_rate``, ...), ``policy``, ``policy_kwargs`` (a ``dict(...)`` string, as in RL Zoo, or a
mapping), ``normalize`` (``true``/``false`` or a ``{'norm_obs': ..., 'norm_reward': ...}`` string
or mapping: VecNormalize), ``n_envs``, ``n_timesteps`` and ``env_kwargs``. train.py's own keys
(not RL Zoo's) are :data:`TRAIN_KEYS`.
"""

from __future__ import annotations

import ast
import copy
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from ..hyperparams import PPO_YAML as YAML_PATH  # (the hyperparameter file, RL Zoo format)

PHASE_ENTRIES = {"step": "SlipRun-v1", "episode": "SlipRun-v0-episode"}
"""train.py's PPO phases -> their entry in :data:`YAML_PATH`: ``step`` (the ppo_step row, from
scratch on SlipRun-v1) and ``episode`` (the ppo_episode row, SlipRun-v0's ``decision="episode"``
as a one-step bandit)."""

PHASE_ENVS = {"step": "SlipRun-v1", "episode": "SlipRun-v0"}
"""The env id each phase trains and is evaluated on."""

ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "policy_kwargs", "normalize", "env_kwargs", "env_wrapper",
            "callback", "frame_stack", "vec_env_wrapper")
"""RL Zoo's keys that are not arguments of SB3's PPO."""

TRAIN_KEYS = ("lr_power", "lr_final_fraction", "bandit_reward")
"""train.py's own keys: ``lr_power`` and ``lr_final_fraction`` (the learning rate is
``lr (1 - progress)^lr_power``, floored at ``lr_final_fraction lr``, progress = simulated steps of
the phase / its budget; a ``lin_`` rate is ``lr_power`` 1) and ``bandit_reward`` (``"mean"`` or
``"log"``, :class:`agents.ppo.bandit.EpisodeBandit`)."""


def load_hyperparams(path: str | Path = YAML_PATH) -> dict[str, dict[str, Any]]:
    """Every entry of a hyperparameter file (``{env_id: entry}``); ValueError if unreadable."""
    from slip_env.files import SMALL_INPUT_MAX_BYTES, read_input_text

    text = read_input_text(path, "hyperparameter file", SMALL_INPUT_MAX_BYTES)
    try:
        data = yaml.safe_load(text)
    except (OSError, yaml.YAMLError) as e:
        raise ValueError(f"cannot read the hyperparameters {str(path)!r}: {str(e).splitlines()[0]}") from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"{path}: expected one mapping of hyperparameters per env id")
    return data


def phase_hyperparams(path: str | Path = YAML_PATH) -> dict[str, dict[str, Any]]:
    """train.py's phases (``{"step": entry, "episode": entry}``) from the file."""
    entries = load_hyperparams(path)
    missing = [e for e in PHASE_ENTRIES.values() if e not in entries]
    if missing:
        raise ValueError(f"{path} has no entry {', '.join(missing)}")
    return {phase: copy.deepcopy(entries[env_id]) for phase, env_id in PHASE_ENTRIES.items()}


def parse_overrides(items: Sequence[str], phases: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``["key:value", "step.key:value", ...]`` -> ``{phase: {key: value}}``. The value is read as
    YAML (``1e-4``, ``true``, ``[64, 64]``, ``"dict(net_arch=[32])"``); a key without a phase prefix
    applies to every phase. ValueError names a malformed item."""
    out: dict[str, dict[str, Any]] = {ph: {} for ph in phases}
    for item in items:
        key, sep, raw = item.partition(":")
        if not sep or not key.strip():
            raise ValueError(f"--hyperparams expects key:value items, got {item!r}")
        key = key.strip()
        phase, dot, name = key.rpartition(".")
        targets = [phase] if dot else list(phases)
        if dot and phase not in phases:
            raise ValueError(f"--hyperparams {item!r}: unknown phase {phase!r}; phases: {', '.join(phases)}")
        value = _value(raw, item)
        for ph in targets:
            out[ph][name] = value
    return out


def _value(raw: str, item: str) -> Any:
    """A ``key:value`` item's value: a number (``1e-3`` too, which YAML 1.1 would read as text),
    else YAML (``true``, ``[64, 64]``, text)."""
    for kind in (int, float):
        try:
            return kind(raw)
        except ValueError:
            pass
    try:
        return yaml.safe_load(raw)
    except yaml.YAMLError:
        raise ValueError(f"--hyperparams {item!r}: the value is not valid YAML") from None


def apply_overrides(hps: Mapping[str, dict[str, Any]], overrides: Mapping[str, Mapping[str, Any]]
                    ) -> dict[str, dict[str, Any]]:
    """A copy of ``hps`` with ``overrides`` applied (each key must be one the phase knows or an SB3
    PPO / RL Zoo / train.py key)."""
    import inspect

    from stable_baselines3 import PPO

    known = set(inspect.signature(PPO.__init__).parameters) | set(ZOO_KEYS) | set(TRAIN_KEYS)
    out = copy.deepcopy(dict(hps))
    for phase, kv in overrides.items():
        for key, value in kv.items():
            if key in RUN_OWNED_KEYS:
                raise ValueError(f"--hyperparams {phase}.{key}: set by the run itself ({RUN_OWNED_KEYS[key]}), "
                                 "not a hyperparameter")
            if key not in known and key not in out[phase]:
                raise ValueError(f"--hyperparams: {key!r} is not a PPO, RL Zoo or train.py hyperparameter")
            if key == "env_kwargs":
                given = env_kwargs_of(value, f"--hyperparams {phase}.env_kwargs")
                owned = [k for k in given if k in RUN_OWNED_ENV_KWARGS]
                if owned:
                    k = owned[0]
                    raise ValueError(f"--hyperparams {phase}.env_kwargs: {k!r} is set by the run itself "
                                     f"({RUN_OWNED_ENV_KWARGS[k]}), not a hyperparameter")
                base = env_kwargs_of(out[phase].get("env_kwargs"), f"{phase}.env_kwargs")
                value = {**given, **{k: v for k, v in base.items() if k in RUN_OWNED_ENV_KWARGS}}
            out[phase][key] = value
    return out


RUN_OWNED_KEYS = {"seed": "--seed", "env": "the phase's env", "device": "--device", "verbose": "the progress output",
                  "tensorboard_log": "--tensorboard", "_init_setup_model": "the trainer"}
"""PPO arguments the run sets itself: never hyperparameters (an override is an error, before any work)."""

RUN_OWNED_ENV_KWARGS = {"participant": "--participant", "target_stride_m": "the participant's targets",
                        "target_cadence_hz": "the participant's targets", "init_noise": "the run's evaluation",
                        "seed": "--seed", "render_mode": "the trainer"}
"""Env arguments the run sets itself: an ``env_kwargs`` override may not name them (the entry's own
values, such as the generalist's ``participant: population``, are kept)."""

POLICIES = ("MlpPolicy",)
"""``policy``: SlipRun's observations are vectors, and the exported actor is an MLP."""

POLICY_KWARGS = ("net_arch", "activation_fn", "log_std_init", "ortho_init", "full_std", "use_expln",
                 "squash_output", "share_features_extractor", "optimizer_kwargs")
"""``policy_kwargs`` keys of SB3's ActorCriticPolicy that an entry may set."""

NET_WIDTH_MAX = 4096
"""Widest hidden layer of ``net_arch``."""

PHASE_ENVS_ALL = {**PHASE_ENVS, "population": "SlipRun-v1"}


def env_kwargs_of(value: Any, name: str) -> dict[str, Any]:
    """An ``env_kwargs`` value as a dict (a mapping or RL Zoo's ``dict(...)`` string; None: empty)."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{name} must be a mapping of env arguments, got {value!r}")
    return dict(value)


def _check_net_arch(value: Any, name: str) -> None:
    def layers(v: Any, label: str) -> None:
        if not isinstance(v, (list, tuple)) or not all(
                isinstance(x, int) and not isinstance(x, bool) and 1 <= x <= NET_WIDTH_MAX for x in v):
            raise ValueError(f"{label} must be a list of layer widths, integers in [1, {NET_WIDTH_MAX}], got {v!r}")

    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in ("pi", "vf")]
        if unknown:
            raise ValueError(f"{name}: unknown key(s) {unknown}; keys: pi, vf")
        for k, v in value.items():
            layers(v, f"{name}.{k}")
    else:
        layers(value, name)


def check_env_kwargs(phase: str, value: Any) -> None:
    """An entry's ``env_kwargs``: a mapping the phase's env accepts (built once, nothing simulated)."""
    import gymnasium as gym

    import slip_env  # noqa: F401 (registers the envs)

    name = f"hyperparameter {phase}.env_kwargs"
    kw = env_kwargs_of(value, name)
    env_id = PHASE_ENVS_ALL.get(phase)
    if env_id is None:
        return
    runner = "population" if phase == "population" else "P1"  # (the run sets it; a population entry draws)
    kw = {"participant": runner, **{k: v for k, v in kw.items() if k != "participant"}}
    spec = gym.spec(env_id)
    try:
        from gymnasium.envs.registration import load_env_creator

        creator = load_env_creator(spec.entry_point) if isinstance(spec.entry_point, str) else spec.entry_point
        creator(**{**spec.kwargs, **kw}).close()  # (not gym.make: no wrappers, no deprecation warning)
    except TypeError as e:
        raise ValueError(f"{name}: {e}") from None
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None


INT_KEYS = {"n_envs": 1, "n_steps": 1, "batch_size": 2, "n_epochs": 1, "n_timesteps": 1}
"""Integer hyperparameters and their lowest allowed value (SB3 normalizes the advantages of a
minibatch: ``batch_size`` 1 is refused by PPO)."""

FLOAT_KEYS = {"learning_rate": (0.0, 1.0, False), "gamma": (0.0, 1.0, True), "gae_lambda": (0.0, 1.0, True),
              "clip_range": (0.0, 10.0, False), "ent_coef": (0.0, 10.0, True), "vf_coef": (0.0, 10.0, True),
              "max_grad_norm": (0.0, 1e6, False), "lr_power": (0.0, 10.0, True), "lr_final_fraction": (0.0, 1.0, True)}
"""Numeric hyperparameters: (low, high, low inclusive); high is inclusive."""


def check_hyperparams(hps: Mapping[str, Mapping[str, Any]]) -> None:
    """ValueError naming the phase, the key and the allowed range of the first bad hyperparameter
    (so that a bad override fails before any training)."""
    from slip_env.checks import check_int, check_range

    for phase, hp in hps.items():
        for key, lo in INT_KEYS.items():
            if key in hp:
                value = hp[key]
                if key == "n_timesteps" and isinstance(value, float) and value.is_integer():
                    value = int(value)  # RL Zoo writes it as a float (!!float 1e6)
                check_int(f"hyperparameter {phase}.{key}", value, lo)
        for key, (lo, hi, lo_inc) in FLOAT_KEYS.items():
            if key in hp:
                value = hp[key]
                if key in ("learning_rate", "clip_range"):
                    schedule(value, f"hyperparameter {phase}.{key}")
                    value = initial_rate(value)
                check_range(f"hyperparameter {phase}.{key}", value, lo, hi, lo_inc, True)
        owned = [k for k in hp if k in RUN_OWNED_KEYS]
        if owned:
            raise ValueError(f"hyperparameter {phase}.{owned[0]}: set by the run itself "
                             f"({RUN_OWNED_KEYS[owned[0]]}), not a hyperparameter")
        if "policy" in hp and hp["policy"] not in POLICIES:
            raise ValueError(f"hyperparameter {phase}.policy must be one of {', '.join(POLICIES)}; got {hp['policy']!r}")
        pk = parse_mapping(hp.get("policy_kwargs"), f"hyperparameter {phase}.policy_kwargs")
        unknown = [k for k in pk if k not in POLICY_KWARGS]
        if unknown:
            raise ValueError(f"hyperparameter {phase}.policy_kwargs: unknown key(s) {', '.join(map(str, unknown))}; "
                             f"keys: {', '.join(POLICY_KWARGS)}")
        if "net_arch" in pk:
            _check_net_arch(pk["net_arch"], f"hyperparameter {phase}.policy_kwargs.net_arch")
        if "log_std_init" in pk:
            check_range(f"hyperparameter {phase}.policy_kwargs.log_std_init", pk["log_std_init"], -20.0, 2.0)
        if "activation_fn" in pk and not (isinstance(pk["activation_fn"], type)
                                          and pk["activation_fn"].__module__.startswith("torch.nn")):
            raise ValueError(f"hyperparameter {phase}.policy_kwargs.activation_fn must be nn.<Module>, "
                             f"got {pk['activation_fn']!r}")
        normalize_arguments(hp, f"hyperparameter {phase}.normalize")
        check_env_kwargs(phase, hp.get("env_kwargs"))
        if hp.get("bandit_reward", "mean") not in ("mean", "log"):
            raise ValueError(f"hyperparameter {phase}.bandit_reward must be one of mean, log; "
                             f"got {hp['bandit_reward']!r}")


# --------------------------------------------------------------------------- to SB3
def _literal(node: ast.AST) -> Any:
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "nn":
        import torch.nn as nn

        return getattr(nn, node.attr)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        return {kw.arg: _literal(kw.value) for kw in node.keywords}
    if isinstance(node, ast.Dict):
        return {_literal(k): _literal(v) for k, v in zip(node.keys, node.values)}  # type: ignore[arg-type]
    if isinstance(node, (ast.List, ast.Tuple)):
        return type(ast.literal_eval(ast.unparse(node)))(_literal(x) for x in node.elts)
    return ast.literal_eval(node)


def parse_mapping(value: Any, name: str) -> dict[str, Any]:
    """An RL Zoo mapping value: a mapping, or a string ``"dict(a=1, b=[2, 3])"`` /
    ``"{'a': 1}"`` (literals and ``nn.<Module>`` only; nothing is executed)."""
    if value is None:
        return {}
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, str):
        try:
            out = _literal(ast.parse(value, mode="eval").body)
        except (SyntaxError, ValueError, AttributeError) as e:
            raise ValueError(f"{name}: cannot read {value!r} ({e})") from None
        if isinstance(out, dict):
            return out
    raise ValueError(f"{name} must be a mapping or a dict(...) string, got {value!r}")


def schedule(value: Any, name: str) -> Any:
    """RL Zoo's schedule syntax: ``"lin_3e-4"`` is a rate decayed linearly from 3e-4 to 0 over the
    run (SB3's progress_remaining goes 1 -> 0); a number stays a constant."""
    if isinstance(value, str):
        if not value.startswith("lin_"):
            raise ValueError(f"{name} must be a number or lin_<number>, got {value!r}")
        try:
            start = float(value[4:])
        except ValueError:
            raise ValueError(f"{name} must be a number or lin_<number>, got {value!r}") from None
        return LinearSchedule(start)
    return value


class LinearSchedule:
    """``progress_remaining * start`` (picklable, so that a saved model loads)."""

    def __init__(self, start: float):
        self.start = float(start)

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.start

    def __repr__(self) -> str:
        return f"lin_{self.start:g}"


def ppo_arguments(hp: Mapping[str, Any]) -> dict[str, Any]:
    """SB3 ``PPO`` keyword arguments of an entry (policy_kwargs parsed, ``lin_`` schedules made;
    RL Zoo's and train.py's own keys left out)."""
    args = {k: v for k, v in hp.items() if k not in ZOO_KEYS and k not in TRAIN_KEYS}
    args["policy_kwargs"] = parse_mapping(hp.get("policy_kwargs"), "policy_kwargs")
    for key in ("learning_rate", "clip_range"):
        if key in args:
            args[key] = schedule(args[key], key)
    return args


def initial_rate(value: Any) -> float:
    """The starting value of a rate or a ``lin_`` schedule."""
    return float(value[4:]) if isinstance(value, str) and value.startswith("lin_") else float(value)


def normalize_arguments(hp: Mapping[str, Any], name: str = "normalize") -> dict[str, bool]:
    """VecNormalize's ``norm_obs`` and ``norm_reward`` of an entry (RL Zoo's ``normalize``: true or
    false, or a mapping of ``norm_obs`` / ``norm_reward`` to true or false; a missing one is true).
    Strict: ``'false'`` (text) is an error, never "true because it is not empty"."""
    value = hp.get("normalize", False)
    if isinstance(value, bool):
        return {"norm_obs": value, "norm_reward": value}
    d = parse_mapping(value, name)
    unknown = [k for k in d if k not in ("norm_obs", "norm_reward")]
    if unknown:
        raise ValueError(f"{name}: unknown key(s) {', '.join(map(str, unknown))}; keys: norm_obs, norm_reward")
    for k, v in d.items():
        if not isinstance(v, bool):
            raise ValueError(f"{name}.{k} must be True or False, got {v!r}")
    return {"norm_obs": d.get("norm_obs", True), "norm_reward": d.get("norm_reward", True)}


HYPERPARAMS: dict[str, dict[str, Any]] = phase_hyperparams()
"""train.py's PPO phases as read from :data:`YAML_PATH` (``{"step": ..., "episode": ...}``)."""
