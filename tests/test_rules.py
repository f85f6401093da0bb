"""Each rule is defined once: the compiled kernel's twins of the measurement rules equal
:mod:`slip_env.measure`, the env's action map is :mod:`slip_env.strategy`'s, the layouts'
constants are generated from their names, the numba cache guard notices a stale cache, and the
env's documented argument defaults are the settings' own."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from slip_env import PARTICIPANTS, ModelOptions, simulate, strategy
from slip_env.env import SlipRunEnv, schema, step, version
from slip_env.env import indices as env_indices
from slip_env.env.core import CFG, INFO, OBS, OBS_HIGH, OBS_LOW, OBS_SPEC, OBS_SPEC_P, OBS_SPEC_V1
from slip_env.measure import amplitude_m, mean_sd, record_amplitude_m, window_mask
from slip_env.model import kernel as K
from slip_env.model import dop853, dop853_steps, dynamics, integrator, integrator_dense, tactics
from slip_env.model import step as model_step
from slip_env.model import indices as model_indices
from slip_env.model import layout as L
from slip_env.model import options as O
from slip_env.model.jit import refresh_stale_cache, source_stamp
from slip_env.model.options import AMPLITUDES
from slip_env.strategy import actions_to_strategies, strategy_to_action


@pytest.mark.parametrize("amplitude", AMPLITUDES)
def test_kernel_amplitude_and_window_equal_the_measure_rules(amplitude):
    for p in PARTICIPANTS.values():
        run = simulate(p, duration_s=30.0, options=ModelOptions(amplitude=amplitude, window_s=7.0))
        amp = run.column("amplitude_m")
        assert np.array_equal(amp, record_amplitude_m(run.records[: run.n_complete], amplitude))
        mask = window_mask(run.column("apex_time_s"), 7.0)
        s = run.summary
        assert mask.sum() == s.n_window > 0
        m, sd = mean_sd(run.column("stride_m")[mask])
        assert m == pytest.approx(s.stride_m, rel=1e-13) and sd == pytest.approx(s.stride_sd_m, rel=1e-9)
        assert np.mean(amp[mask]) * 1e3 == pytest.approx(s.amplitude_mm, rel=1e-13)


def test_amplitude_definitions_and_unknown_one():
    assert amplitude_m(1.10, 0.98, 1.05, 1.00, "half_peak_to_peak") == pytest.approx(0.06)
    assert amplitude_m(1.10, 0.98, 1.05, 1.00, "peak_to_peak") == pytest.approx(0.12)
    assert amplitude_m(1.10, 0.98, 1.05, 1.00, "apex_above_touchdown") == pytest.approx(0.05)
    with pytest.raises(ValueError, match="amplitude must be one of"):
        amplitude_m(1.0, 0.9, 1.0, 0.9, "rms")


def test_window_of_a_short_run():
    assert window_mask(np.array([]), 20.0).tolist() == []
    assert window_mask(np.array([0.4]), 20.0).tolist() == [False]  # the first step has no stride
    assert window_mask(np.array([0.4, 0.8, 30.0, 50.0]), 20.0).tolist() == [False, False, True, True]


def test_env_action_map_is_the_strategy_map():
    env = SlipRunEnv("P3")
    rng = np.random.default_rng(1)
    z = rng.uniform(-1.5, 1.5, size=(20, 4))
    w, e = actions_to_strategies(z, PARTICIPANTS["P3"].e_min_j)
    for i in range(len(z)):
        ww, ee = env.action_to_controls(z[i])
        assert ww == tuple(w[i]) and ee == e[i]  # bit for bit: one compiled function
    a = strategy_to_action((0.5, 1.25, 2.0), 850.0, 770.0)
    assert a.tolist() == [-0.5, 0.25, 1.0, 80.0 / 150.0 - 1.0]
    assert strategy_to_action((1, 1, 1), None, 770.0).shape == (3,)


def test_layout_constants_are_generated_from_the_names():
    for lay in L.LAYOUTS + (OBS, INFO, CFG):
        for i, (key, field) in enumerate(zip(lay.keys, lay.fields)):
            assert lay.index(field) == i
            if lay in L.LAYOUTS:
                assert getattr(model_indices, f"{lay.prefix}_{key}") == i
    assert (K.NP, K.NS, K.NR, K.NU) == (L.PARAMS.size, L.STATE.size, L.RECORD.size, L.SUMMARY.size)
    assert L.STATUS_NAMES[K.ST_NONFINITE] == "nonfinite"
    with pytest.raises(KeyError, match="not a R_ column"):
        L.RECORD.index("stride_mm")
    with pytest.raises(ValueError, match="unique"):
        L.Layout("X", (("A", "a"), ("A", "b")))
    assert OBS.fields == tuple(f[1] for f in OBS_SPEC_V1 + OBS_SPEC_P) and OBS_SPEC_V1[: len(OBS_SPEC)] == OBS_SPEC
    assert OBS_LOW.tolist() == [f[2] for f in OBS_SPEC] and OBS_HIGH.tolist() == [f[3] for f in OBS_SPEC]


def test_cache_guard_recompiles_only_a_stale_module():
    assert refresh_stale_cache(lambda: 7, {"__name__": "m"}, 7) is False
    assert refresh_stale_cache(lambda: 7, {"__name__": "m"}, 8) is True
    # the kernel's machine code freezes the layout's constants, options.MIN_STEP_S, the tactics'
    # signal and actuator codes and the DOP853 tableau
    assert K.dependency_stamp() == K.DEPENDENCY_STAMP == source_stamp(L, model_indices, O, tactics, dop853, dynamics,
                                                                      dop853_steps, integrator, integrator_dense,
                                                                      model_step)
    assert model_step.dependency_stamp() == source_stamp(L, model_indices, O, tactics, dop853, dynamics, dop853_steps,
                                                         integrator, integrator_dense)
    assert integrator.dependency_stamp() == source_stamp(L, model_indices, O, dop853, dynamics, dop853_steps)
    assert integrator_dense.dependency_stamp() == source_stamp(L, model_indices, O, dop853, dynamics, dop853_steps,
                                                               integrator)
    assert dop853_steps.dependency_stamp() == source_stamp(dynamics)
    # the env's step freezes the layouts' constants and observation bounds, the action map and the
    # versions' reward rules
    assert step.dependency_stamp() == step.DEPENDENCY_STAMP == source_stamp(L, model_indices, strategy, schema,
                                                                            env_indices, version)


@pytest.mark.parametrize("version", [0, 1])
def test_env_docstring_states_the_settings_defaults(version):
    """The Arguments table of each version's contract restates its settings' and reward's defaults."""
    from slip_env.env import SlipRunV1Env
    from slip_env.env.core import SETTINGS

    doc = (SlipRunEnv, SlipRunV1Env)[version].__doc__
    rows = dict(re.findall(r"^\s*\| (\w[\w, ]*) \| ([^|]+) \|", doc, re.M))
    table = {}
    for names, default in rows.items():
        for name in names.split(", "):
            table[name.strip()] = default.strip()
    settings_cls, reward_cls = SETTINGS[version]
    for f in dataclasses.fields(settings_cls) + dataclasses.fields(reward_cls):
        if f.name == "options":
            continue
        want = f'"{f.default}"' if isinstance(f.default, str) else str(f.default)
        assert table[f.name] == want, f.name


def test_time_to_target_is_when_the_per_step_stride_stays_within_tolerance():
    from slip_env.measure import time_to_target

    t = np.arange(10.0)
    target = 0.8
    stride = np.array([0.0, 0.9, 0.801, 0.79, 0.8015, 0.7985, 0.8, 0.8019, 0.8, 0.799])
    assert time_to_target(t, stride, target) == (4.0, 5)  # from step 4 on within 2 mm, to the end
    assert time_to_target(t, np.append(stride[:-1], 0.81), target) is None  # off at the last step
    assert time_to_target(t, np.full(10, 0.8), target) == (1.0, 2)  # the first step has no stride
    assert time_to_target(np.array([]), np.array([]), target) is None
