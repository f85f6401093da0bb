"""Checks of what the envs are given (actions, seeds, reset options, init_noise, render_mode): a
one-line ValueError naming the argument and what it allows, before anything changes."""

from __future__ import annotations

import numbers
from typing import Any, Mapping, Sequence

import numpy as np

from ..checks import check_range, shown


def check_init_noise(value: Any) -> float:
    return check_range("init_noise", value, 0.0, 1.0, True, True)


def check_render_mode(render_mode: Any, allowed: Sequence[str]) -> None:
    if render_mode is not None and render_mode not in allowed:
        raise ValueError(f"render_mode must be None or one of {', '.join(map(repr, allowed))}, "
                         f"got {shown(render_mode)}")


_F64 = np.dtype(np.float64)


def check_actions(actions: Any, shape: tuple[int, ...], name: str = "action") -> np.ndarray:
    """``actions`` as a float64 array of exactly ``shape``: ``(action_dim,)`` for a single env
    (Gymnasium's ``Box.contains`` semantics for the shape: lists and tuples are arrays), ``(num_envs,
    action_dim)`` for a vector env. A ValueError naming ``name``, the shape wanted and the one given,
    on any other shape (nothing is reshaped or broadcast), on a non-numeric dtype (strings, complex,
    objects) and on a NaN or inf entry. Finite values are returned as they are (the step clips them
    to [-1, 1]). Costs one shape comparison on a well-formed array."""
    if type(actions) is np.ndarray:
        a = actions
    else:
        try:
            a = np.asarray(actions)
        except (TypeError, ValueError):  # ragged nesting
            raise ValueError(f"{name} must be an array of numbers of shape {shape}, got {shown(actions)}") from None
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape} (the action space's Box(-1, 1, {shape})), "
                         f"got shape {a.shape}")
    if a.dtype is not _F64:
        if a.dtype.kind not in "biuf":
            raise ValueError(f"{name} must be numbers (bool, int or float) of shape {shape}, got dtype {a.dtype}")
        a = a.astype(_F64)
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"{name} must be finite (NaN/inf are rejected; finite values are clipped to "
                         f"[-1, 1]); got {a[tuple(bad)]} at index {tuple(int(x) for x in bad)}")
    return a


SEED_RULE = "None or an integer >= 0"
"""What a single env's ``reset(seed=...)`` accepts (Gymnasium's rule; numpy integers too)."""


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """``seed`` as a Python int (or None); ValueError naming ``name`` and :data:`SEED_RULE` unless it
    is None or an integer >= 0 (numpy's too; not a bool)."""
    if seed is None:
        return None
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool) and seed >= 0:
        return int(seed)
    raise ValueError(f"{name} must be {SEED_RULE}, got {shown(seed)}")


def check_row_seeds(seed: Any, n: int) -> list[int | None]:
    """A vector env's ``reset(seed=...)`` as one seed per row, as Gymnasium's ``SyncVectorEnv`` reads
    it: None (every row keeps drawing from its generator, or gets a fresh one), an integer s >= 0
    (row i gets s + i) or a list, tuple or 1-D integer array of ``n`` entries, each None or an
    integer >= 0. Anything else is a ValueError naming ``seed`` and what is allowed."""
    rule = f"{SEED_RULE}, or a list of num_envs={n} entries each {SEED_RULE}"
    if seed is None:
        return [None] * n
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
        if seed >= 0:
            return [int(seed) + i for i in range(n)]
    elif isinstance(seed, (list, tuple)) or (isinstance(seed, np.ndarray) and seed.ndim == 1):
        if len(seed) != n:
            raise ValueError(f"seed must be {rule}; got {len(seed)} entries")
        out = []
        for i, s in enumerate(seed):
            try:
                out.append(check_seed(s))
            except ValueError:
                raise ValueError(f"seed must be {rule}; got seed[{i}] = {shown(s)}") from None
        return out
    raise ValueError(f"seed must be {rule}; got {shown(seed)}")


def check_reset_options(options: Any, allowed: Sequence[str]) -> dict[str, Any]:
    """``reset(options=...)`` as a new dict (None: empty); ValueError unless it is None or a dict
    whose keys are all in ``allowed`` (the message lists them)."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"options must be None or a dict with keys among {', '.join(allowed)}; "
                         f"got {type(options).__name__}")
    unknown = sorted(map(str, set(options) - set(allowed)))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; allowed: {', '.join(allowed)}")
    return dict(options)
