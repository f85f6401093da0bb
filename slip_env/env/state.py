"""The full state of a SlipRun env as plain data, for checkpoints that resume bit for bit.

A state is a pair ``(meta, arrays)``: ``meta`` is JSON-ready (flags, random-generator states),
``arrays`` maps names to numpy arrays (the kernel's batch arrays: parameters, states, records,
controls, observations, ...). Both are read back without pickle, and a restore checks every
array's name, shape and dtype against the live env first, so a state of another env, another
``num_envs`` or another version is refused with a ``ValueError`` naming ``source`` (the file it
came from) and the array, before anything is changed.

The envs' ``get_state()`` and ``set_state(state, source)`` use these helpers; every numpy array
attribute of :class:`slip_env.env.core.RunnerBatch` is captured, so an array added there is
captured too.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")
"""numpy bit generators a saved generator state may name (anything else is refused)."""

State = tuple[dict[str, Any], dict[str, np.ndarray]]
"""``(meta, arrays)``: JSON-ready data and named numpy arrays."""


def _plain(x: Any) -> Any:
    """``x`` with numpy arrays and scalars turned into lists and Python numbers (JSON-ready)."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def generator_state(g: np.random.Generator | None) -> dict[str, Any] | None:
    """A generator's bit-generator state as JSON-ready data (``None`` for no generator)."""
    return None if g is None else _plain(g.bit_generator.state)


def generator_from_state(state: Mapping[str, Any] | None, source: str) -> np.random.Generator | None:
    """The generator a :func:`generator_state` describes; ValueError naming ``source`` if the state
    is not one of :data:`BIT_GENERATORS`' or does not fit it."""
    if state is None:
        return None
    name = state.get("bit_generator") if isinstance(state, Mapping) else None
    if name not in BIT_GENERATORS:
        raise ValueError(f"{source}: unknown random generator state (bit generator {name!r}; "
                         f"allowed: {', '.join(BIT_GENERATORS)})")
    bit = getattr(np.random, name)()
    st = dict(state)
    if name == "MT19937":
        st["state"] = {**st["state"], "key": np.asarray(st["state"]["key"], dtype=np.uint32)}
    try:
        bit.state = st
    except (TypeError, ValueError, KeyError) as e:
        raise ValueError(f"{source}: damaged random generator state ({e})") from None
    return np.random.Generator(bit)


def copy_generator(g: np.random.Generator | None) -> np.random.Generator | None:
    """An independent generator in ``g``'s state (``None`` for no generator)."""
    if g is None:
        return None
    bit = type(g.bit_generator)()
    bit.state = g.bit_generator.state
    return np.random.Generator(bit)


def load_generator(dst: np.random.Generator | None, src: np.random.Generator | None,
                   state: Any = None) -> np.random.Generator | None:
    """``dst`` put in ``src``'s state (``state``: ``src.bit_generator.state``, if already read), in
    place where it is another generator of the same kind, else :func:`copy_generator` of ``src``."""
    if src is None:
        return None
    if dst is None or dst is src or type(dst.bit_generator) is not type(src.bit_generator):
        return copy_generator(src)
    dst.bit_generator.state = src.bit_generator.state if state is None else state
    return dst


def check_arrays(live: Mapping[str, np.ndarray], saved: Mapping[str, np.ndarray], source: str, what: str) -> None:
    """ValueError naming ``source`` unless ``saved`` has exactly ``live``'s names, each with the
    same shape and dtype."""
    missing, extra = sorted(set(live) - set(saved)), sorted(set(saved) - set(live))
    if missing or extra:
        raise ValueError(f"{source}: {what} does not match this env (missing {missing or 'none'}, "
                         f"unexpected {extra or 'none'})")
    for name, a in live.items():
        b = saved[name]
        if b.shape != a.shape or b.dtype != a.dtype:
            raise ValueError(f"{source}: {what} {name} is {b.dtype}{list(b.shape)}, this env has {a.dtype}{list(a.shape)}")


def batch_arrays(batch: Any) -> dict[str, np.ndarray]:
    """Copies of every numpy array attribute of a :class:`slip_env.env.core.RunnerBatch`."""
    return {k: v.copy() for k, v in vars(batch).items() if isinstance(v, np.ndarray)}


def set_batch_arrays(batch: Any, arrays: Mapping[str, np.ndarray], source: str) -> None:
    """Write :func:`batch_arrays`' output back in place (checked first, see :func:`check_arrays`)."""
    live = {k: v for k, v in vars(batch).items() if isinstance(v, np.ndarray)}
    check_arrays(live, arrays, source, "runner batch")
    for name, a in live.items():
        a[...] = arrays[name]


def arrays_and_flags(batch: Any, flag_name: str, flags: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`batch_arrays` plus a copy of the env's per-row ``flags`` under ``flag_name``."""
    return {**batch_arrays(batch), flag_name: flags.copy()}


def set_arrays_and_flags(batch: Any, flag_name: str, flags: np.ndarray, arrays: Mapping[str, np.ndarray],
                         source: str) -> None:
    """Restore :func:`arrays_and_flags`' output in place (all of it checked first)."""
    check_arrays({flag_name: flags}, {flag_name: arrays.get(flag_name, np.zeros(0))}, source, "env")
    set_batch_arrays(batch, {k: v for k, v in arrays.items() if k != flag_name}, source)
    flags[...] = arrays[flag_name]


__all__ = ["BIT_GENERATORS", "State", "generator_state", "generator_from_state", "copy_generator", "load_generator", "check_arrays", "batch_arrays",
           "set_batch_arrays", "arrays_and_flags", "set_arrays_and_flags"]
