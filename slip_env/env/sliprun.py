"""``SlipRun-v0``: the SLIP + motion-tactics runner as a Gymnasium environment.

One environment step is one running step (apex to apex) of the fast compiled simulator
(:mod:`slip_env.model.kernel`). The policy chooses the tactic weights (and optionally E_ref), the
simulator runs the step, and the reward measures how far the step's stride, cadence and
speed are from the participant's targets. See :class:`SlipRunEnv` for the full contract; the
arithmetic is :mod:`slip_env.env.core`'s, shared with the vector env.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np

from ..model.participants import Participant
from .batch import RowUpdate, RunnerBatch
from .indices import NI
from .render import HumanWindow, require_pygame
from .runner import RunnerConfig
from .schema import action_space_for, step_info
from .versions import settings_from_kwargs, observation_space
from .state import State, arrays_and_flags, generator_from_state, generator_state, set_arrays_and_flags
from .validation import check_actions, check_render_mode, check_reset_options, check_seed

RESET_OPTIONS = ("participant", "init_noise")
"""The keys ``reset(options=...)`` accepts."""

RENDER_HISTORY_STEPS = 8
"""Recorded steps drawn as the COG trace by ``render()``."""


class SlipRunEnv(gym.Env):
    r"""
    ## Description

    A planar spring-loaded inverted pendulum (SLIP) runner with the three "motion tactics" of
    Kitagawa, Tanaka, Murai and Kusaka, *Motion Tactics Model Combining Multiple Tactics to
    Represent Individual Differences in Human Running Motion*, Appl. Sci. 2025, 15(6), 3221
    (Eq. 4-10). After every step the tactics adapt the leg stiffness (speed tactic T_k), the
    landing angle (stability tactic T_theta) and the push-off force (energy tactic T_f) with
    gains K_j = w_j K_j_base (Table 3). The agent chooses the tactic weights w_j (and the
    reference energy E_ref) and is rewarded for running with the participant's stride and
    cadence (Table 5) at the treadmill speed v_ref = 2.22 m/s (section 4.1).

    **One environment step is one running step**, apex to apex, of the fast compiled simulator.
    Step with action a_t: map a_t to (w, E_ref); write K_j = w_j K_j_base and E_ref into the
    runner's kernel parameters; ``kernel.update_controls`` (the tactics, using the last step's
    measurements); ``kernel.simulate_step``. This is the sequence of ``kernel.run_one``, so a
    constant action reproduces ``simulate(participant, weights, e_ref_j)`` step for step (bit
    for bit, records equal).

    ## Action Space

    ``Box(-1, 1, (4,), float32)``, or ``(3,)`` with ``energy_action=False``. Affine map:

    | index | action | mapped to | range |
    |---|---|---|---|
    | 0 | a_0 | w_k = 1 + a_0 | [0, 2] |
    | 1 | a_1 | w_theta = 1 + a_1 | [0, 2] |
    | 2 | a_2 | w_f = 1 + a_2 | [0, 2] |
    | 3 | a_3 | E_ref = E_min + 150 (1 + a_3) J | [E_min, E_min + 300] J |

    E_min is the participant's Table 3 value; [0, 2] is the weight range and E_min..E_min + 300 J
    the E_ref sweep of section 3.2.3. Without the energy component E_ref is the constructor's
    ``e_ref_j`` (default: Table 4). Contract: an action has exactly the space's shape (4,) (or (3,);
    a list or tuple of numbers too, as in ``Box.contains``; (1, 4), (2, 2) or a scalar raise
    ``ValueError`` naming the shapes); finite out-of-range entries are clipped to [-1, 1]; NaN, inf
    or non-numbers raise ``ValueError``; float64 actions are used at full precision.
    ``decision="step"`` applies every action; ``decision="episode"`` holds the first action
    of the episode for the whole run (later actions are checked but ignored), a constant
    strategy as in the paper's grid search.

    ## Observation Space

    ``Box(low, high, (14,), float32)`` with finite bounds; every entry is clipped into its
    bounds (NaN -> 0 first), so observations are always finite and inside the space.

    | index | name | low | high | meaning |
    |---|---|---|---|---|
    | 0 | stride_m | 0 | 5 | last step's stride, touchdown to touchdown (m) |
    | 1 | cadence_hz | 0 | 20 | 1 / touchdown-to-touchdown time (steps/s) |
    | 2 | speed_mps | 0 | 20 | last step's mean speed v_ave (m/s) |
    | 3 | stride_error | -20 | 20 | (stride - stride*) / scale_stride_m |
    | 4 | cadence_error | -20 | 20 | (cadence - cadence*) / scale_cadence_hz |
    | 5 | speed_error | -20 | 20 | (v_ave - v_ref) / scale_speed_mps |
    | 6 | energy_error | -20 | 20 | (E - E_ref) / 100 J (last flight's energy) |
    | 7 | k_rel | 0 | 10 | k / participant's k (Table 1) |
    | 8 | theta_rad | -1.5 | 1.5 | landing angle for the next step (rad) |
    | 9 | f_in_rel | -10 | 10 | push-off force f_in / (m g) |
    | 10 | apex_height_m | 0 | 10 | COG height at the current apex (m) |
    | 11 | apex_vx_mps | -20 | 20 | horizontal speed at the current apex (m/s) |
    | 12 | speed_error_prev | -20 | 20 | controller's stored -e_v(i-1) / scale_speed_mps |
    | 13 | time_frac | 0 | 1 | elapsed time / duration_s |

    Stride and cadence need two touchdowns: they and their errors are 0 on the first step and at
    reset; speed and its error are 0 at reset. At reset E is the initial apex energy and E_ref the
    nominal one (``e_ref_j``); afterwards E_ref is the one of the last action.

    ## Rewards

    With e_s = (stride - stride*) / s_stride, e_c = (cadence - cadence*) / s_cadence,
    e_v = (v_ave - v_ref) / s_speed and the soft clip q(e) = e^2 / (1 + e^2 / term_clip) (~e^2 for
    small e, increasing, always below ``term_clip``, so rewards are finite and bounded):

        r = -(w_stride q(e_s) + w_cadence q(e_c) + w_speed q(e_v))        (e_s = e_c = 0 on step 1)

    Defaults s_stride = 5 mm, s_cadence = 0.02 steps/s, s_speed = 0.02 m/s, term_clip = 100: a 2 mm
    stride error costs 0.16 and 1 mm 0.04 per step, while errors up to ~10 cm stay on the
    increasing part, so the reward discriminates at the millimetre level. A fall ends the episode
    with ``r = -(fall_penalty + term_clip (w_stride + w_cadence + w_speed) n_left)``, n_left =
    (duration_s - t) x cadence* the steps left, so falling is never cheaper than running on. The
    terms are in ``info`` (``reward_stride``, ``reward_cadence``, ``reward_speed``, ``reward_fall``).

    ## Starting State

    The participant's initial apex of Table 2 (theta0, vx0, y0; vy = 0), k of Table 1 and
    f_in = 0. With ``init_noise`` = s in [0, 1], theta0, vx0 and y0 are perturbed uniformly by
    +- 2 s deg, +- 0.1 s m/s and +- 0.02 s m, drawn from the env's seeded ``np_random``.

    ## Episode End

    * Termination: a fall, i.e. the kernel's status is not ``"ok"`` (apex below touchdown height,
      COG below ``floor_frac`` L0, running backwards, no take-off, non-finite state);
      ``info["fall_reason"]`` names it.
    * Truncation: the apex time reaches ``duration_s`` (60 s by default, the paper's run length).

    ``step`` after the episode ended (or before the first ``reset``) raises ``RuntimeError``: as
    Gymnasium's contract says, an ended episode needs a ``reset``.

    ## Arguments

    Keyword arguments (defaults: :class:`~slip_env.env.core.EnvSettings` and
    :class:`~slip_env.env.core.RewardSpec`, which these rows restate):

    | argument | default | meaning |
    |---|---|---|
    | participant | "P1" | "P1".."P4", a TOML path or a ``Participant`` |
    | decision | "step" | "step" or "episode" (hold the first action) |
    | energy_action | True | 4th action component sets E_ref; else E_ref = e_ref_j |
    | e_ref_j | None | E_ref (J) without energy action; None = Table 4 |
    | duration_s | 60.0 | run length (s), (0, 3600] |
    | target_stride_m | None | stride target (m); None = Table 5 experimental mean |
    | target_cadence_hz | None | cadence target (steps/s); None = Table 5 experimental mean |
    | w_stride, w_cadence, w_speed | 1.0 | reward weights, >= 0 |
    | scale_stride_m | 0.005 | stride error scale (m) |
    | scale_cadence_hz | 0.02 | cadence error scale (steps/s) |
    | scale_speed_mps | 0.02 | speed error scale (m/s); speed target = participant's v_ref |
    | term_clip | 100.0 | bound of each reward term |
    | fall_penalty | 100.0 | extra penalty on a fall |
    | init_noise | 0.0 | initial-state perturbation scale in [0, 1] |
    | options | DEFAULT_OPTIONS | the simulator's open modelling choices (``ModelOptions``) |
    | render_mode | None | None, "rgb_array" or "human" (a pygame window: the ``human`` extra) |

    ``reset(seed=..., options={"participant": ..., "init_noise": ...})``: Gymnasium seeding (seed
    None or an integer >= 0); the options change the env's participant (targets and E_ref defaults
    follow it unless given to the constructor) and noise from this reset on, and persist across
    later resets. A bad seed, a non-dict ``options``, an unknown key or a bad value raises
    ``ValueError`` naming it before anything changes: the env is as it was (mid-episode, it can go
    on stepping).

    ``render_mode="rgb_array"`` returns a (400, 600, 3) uint8 picture: ground, the leg at the next
    landing angle, the mass and the COG trace of the last steps; ``render_mode="human"`` shows it in
    a pygame window at every reset and step (``pip install "sliprun[human]"``).

    The registered spec's ``max_episode_steps`` (:data:`slip_env.env.registration.MAX_EPISODE_STEPS`)
    is the most running steps any allowed run can take (``duration_s`` <= 3600 s; the kernel ends a
    run at that count as ``step_limit``): the truncation Gymnasium sees, which never cuts an episode
    short: episodes end by simulated time first. The spec has no ``reward_threshold``: the return
    depends on the runner, its target and ``duration_s``, so no one number means "solved"; success
    is the steady stride and cadence within the accuracy target
    (``agents.evaluate.Evaluation.meets_target``).

    ## Vectorized environment

    ``gymnasium.make_vec("SlipRun-v0", num_envs=N, vectorization_mode="vector_entry_point")``
    returns :class:`slip_env.vector_env.SlipRunVectorEnv`, which advances all N runners with one
    compiled kernel call per step and gives exactly what N of these envs give (seeds seed + i).
    For Stable-Baselines3 use ``agents.vec_env.SlipRunSB3VecEnv``.

    ``participant="population"``: a new runner of :mod:`slip_env.population`'s training split at
    every reset, drawn with the env's generator (the vector env: one per row, from the row's), each
    with its own feasible target (so ``target_stride_m``, ``target_cadence_hz`` and ``e_ref_j`` must
    be None); ``reset(options={"participant": ...})`` picks one runner instead (and
    ``"population"`` draws again). ``env.unwrapped.participant`` is the runner in use.

    ## Version History

    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 3}
    version = 0

    def __init__(self, participant: str | Participant = "P1", *, init_noise: float = 0.0,
                 render_mode: str | None = None, **kwargs: Any):
        check_render_mode(render_mode, self.metadata["render_modes"])
        if render_mode == "human":
            require_pygame()  # (checked before any work)
        settings, reward = settings_from_kwargs(kwargs, self.version)
        cfg = RunnerConfig.build(participant, settings, reward, self.version)
        self.render_mode = render_mode
        self._window: HumanWindow | None = None
        self.action_space = action_space_for(cfg.energy_action, cfg.options.n_tactics)
        self._action_shape: tuple[int, ...] = self.action_space.shape
        self.observation_space = observation_space(self.version, cfg.amplitude_on)
        self._batch = RunnerBatch([cfg], [init_noise])
        self._active = np.ones(1, dtype=np.bool_)
        self._history: deque[np.ndarray] = deque(maxlen=RENDER_HISTORY_STEPS)
        self._needs_reset = True

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> RunnerConfig:
        """The runner's settings (participant, targets, E_ref, decision, duration, reward)."""
        return self._batch.configs[0]

    @property
    def participant(self) -> Participant:
        return self.config.participant

    @property
    def last_record(self) -> np.ndarray:
        """The last simulated step's record (layout ``kernel.R_*``), a copy."""
        return self._batch.records[0].copy()

    @property
    def kernel_state(self) -> np.ndarray:
        """The runner's kernel state (layout ``kernel.S_*``), a copy."""
        return self._batch.states[0].copy()

    def action_to_controls(self, action: Any) -> tuple[tuple[float, ...], float]:
        """The (w_k, w_theta, w_f) and E_ref (J) an action maps to (clipped; NaN/inf rejected);
        the weights are (w_k, w_theta, w_f, w_p) with the fourth tactic (``options.weight_labels``)."""
        ctl = self._batch.controls(check_actions(action, self._action_shape)[None])[0]
        weights = tuple(float(x) for x in ctl[:3]) + tuple(float(x) for x in ctl[4:])
        return weights, float(ctl[3])

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        seed = check_seed(seed)
        update = self._prepare_reset_options(options)  # checked before anything changes
        super().reset(seed=seed)
        if update is not None:
            self._batch.apply(update)
        self._batch.reset_rows(np.zeros(1, dtype=np.int64), [self.np_random])
        self._history.clear()
        self._needs_reset = False
        if self.render_mode == "human":
            self.render()
        return self._batch.obs[0].copy(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ended)")
        acts = check_actions(action, self._action_shape)[None]
        info_row = np.empty((1, NI))
        self._batch.step(acts, self._active, info_row)
        reward, terminated, truncated, info = step_info(info_row[0], self._batch.amplitude)
        self._needs_reset = terminated or truncated
        if self.render_mode is not None and not terminated:
            self._history.append(self._batch.records[0].copy())
        if self.render_mode == "human":
            self.render()
        return self._batch.obs[0].copy(), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        from .render import render_runner

        frame = render_runner(list(self._history), self._batch.states[0], self._batch.params[0])
        if self.render_mode == "human":
            if self._window is None:
                self._window = HumanWindow(self.metadata["render_fps"])
            self._window.show(frame)
            return None
        return frame

    def close(self) -> None:
        if getattr(self, "_window", None) is not None:
            self._window.close()
            self._window = None
        super().close()

    # ------------------------------------------------------------------ state
    def get_state(self) -> State:
        """``(meta, arrays)`` (:mod:`slip_env.env.state`): the generator, whether the env must be
        reset, and the runner's kernel arrays. JSON-ready data and numpy arrays only."""
        meta = {"np_random": generator_state(self._np_random), "np_random_seed": self._np_random_seed,
                "needs_reset": bool(self._needs_reset)}
        return meta, arrays_and_flags(self._batch, "active", self._active)

    def set_state(self, state: State, source: str) -> None:
        """Restore :meth:`get_state`'s output (an env built with the same arguments); ValueError
        naming ``source`` if it does not fit this env (checked before anything changes)."""
        meta, arrays = state
        rng = generator_from_state(meta["np_random"], source)
        set_arrays_and_flags(self._batch, "active", self._active, arrays, source)
        self._np_random, self._np_random_seed = rng, meta["np_random_seed"]
        self._needs_reset = bool(meta["needs_reset"])

    # ------------------------------------------------------------------ helpers
    def _prepare_reset_options(self, options: Any) -> RowUpdate | None:
        """``reset``'s options checked (ValueError naming the option and what it allows) and turned
        into the update ``reset`` applies; None without options. Changes nothing."""
        opts = check_reset_options(options, RESET_OPTIONS)
        if not opts:
            return None
        configs = None
        if "participant" in opts:
            try:
                configs = [self.config.with_participant(opts["participant"])]
            except ValueError as e:
                raise ValueError(f"options['participant']: {e}") from None
        noise = [opts["init_noise"]] if "init_noise" in opts else None
        return self._batch.prepare(np.zeros(1, dtype=np.int64), configs, noise)


class SlipRunV1Env(SlipRunEnv):
    r"""
    ## Description

    ``SlipRun-v1``: the runner of ``SlipRun-v0`` (the same model, step and action layout) with
    rewards, an action range and observations made for standard reinforcement learning: a
    standard algorithm with standard settings learns it from scratch (docs/TUNING.md,
    "SlipRun-v1"). One environment step is one running step; the action sets the tactic weights
    and the reference energy for that step.

    ## Action Space

    ``Box(-1, 1, (4,), float32)``, or ``(3,)`` with ``energy_action=False``:

    | index | action | mapped to | range |
    |---|---|---|---|
    | 0-2 | a_j | w_j = 1 + a_j (w_k, w_theta, w_f) | [0, 2] |
    | 3 | a_3 | E_ref = E* + h a_3 | [E* - h, E* + h] J |

    E* is :func:`slip_env.strategy.feasible_energy_j` of the runner at its target stride: the
    energy at which the model runs that stride at v_ref, derived from its geometry (nothing fitted);
    h = ``e_ref_half_span_j`` (40 J). The neutral action (weights 1, E*) already runs near the
    target: for P1-P4, E* is 3.0-4.5 J below the E_ref that meets it, 20-31 mm of stride short.

    With ``decision="step"`` the controls in effect follow the action with a first-order lag,
    u <- u + ``control_filter`` (u(action) - u), from (1, 1, 1, E*) at reset (0.25: a time
    constant of about 4 steps). The tactics integrate their inputs step by step, so per-step
    exploration noise without the lag makes most runs fall within a few steps
    (:data:`slip_env.env.core.CONTROL_FILTER`); ``control_filter=1`` applies each action at once.

    With ``action_increment=s`` (off by default; the generalist's setting is 0.1) the first
    action of an episode sets the controls at once (as with ``control_filter=1``: the starting
    strategy, chosen from the initial apex) and each later action is the step's change of the
    controls in action units: u <- u + s a (weights by up to s, E_ref by up to s h joules per
    step), kept in the box; ``control_filter`` is then not used. The env integrates, so a policy that tunes any runner only
    has to map its errors to corrections (docs/TUNING.md, "The generalist").

    With the fourth tactic (``options=ModelOptions(potential_tactic=...)``, docs/MODEL.md, "The
    fourth tactic") the action has one more entry, last: w_p = 1 + a (index 4, or 3 without the
    energy component), the weight of T_p (K_p = w_p K_p_base); it follows the same lag or
    increment rule as the other weights. The fourth tactic's reference is ``target_amplitude_m``.

    ## Observation Space

    ``Box(low, high, (19,), float32)``: SlipRun-v0's 14 entries, then the controls in effect and
    a coarse stride error (what a closed-loop tuner needs: with the energy action in effect in
    the observation, a memoryless policy can integrate the stride error):

    | index | name | low | high | meaning |
    |---|---|---|---|---|
    | 0-13 | (as SlipRun-v0) | | | |
    | 14-16 | w_k_in_effect, w_theta_in_effect, w_f_in_effect | -1 | 1 | w_j - 1 of the step just run |
    | 17 | e_ref_in_effect | -1 | 1 | (E_ref - E*) / h of the step just run |
    | 18 | stride_error_coarse | -10 | 10 | (stride - stride*) / 0.1 m |

    With ``normalize_obs=True`` six entries are in the runner's own units, so that one policy sees
    runners of every speed and size alike (``slip_env.env.v1.OBS_NORMALIZED``): stride /
    target stride (0), cadence / target cadence (1), speed / v_ref (2), (E - E_ref) / (m g L0) (6),
    apex height / L0 (10) and apex vx / v_ref (11), each kept in its box. The rest is unchanged.

    With the fourth tactic or ``w_amplitude > 0``, three more (22 entries):

    | index | name | low | high | meaning |
    |---|---|---|---|---|
    | 19 | amplitude_error | -20 | 20 | (amplitude - target_amplitude_m) / scale_amplitude_m; 0 at reset |
    | 20 | p_control | -1.5 | 1.5 | T_p's control for the next step (rad; m for the rest length) |
    | 21 | w_p_in_effect | -1 | 1 | w_p - 1 of the step just run (0 without the fourth tactic) |

    ## Rewards

    A per-step reward in (0, 1], like Hopper's healthy reward: the weighted mean of closeness
    terms c(e) = 1 / (1 + |e|) of the normalised stride, cadence and speed errors,

        r = (w_stride c(e_s) + w_cadence c(e_c) + w_speed c(e_v)) / (w_stride + w_cadence + w_speed)

    with e_s = (stride - stride*) / scale_stride_m, e_c, e_v as in SlipRun-v0 (e_s = e_c = 0 on
    the first step). It is 1 on target and decreases with every error without flattening: 0.71 at
    2 mm of stride, 0.33 at 1 cm, 0.048 at 10 cm, 0.024 at 20 cm (halving again as the error
    doubles). A fall ends the episode with reward 0: every reward is positive, so falling only
    loses the rewards of the steps left and never pays. The terms are in ``info``, each as its
    share of the reward, w_j c(e_j) / (w_stride + w_cadence + w_speed), so that they sum to it
    (``reward_stride``, ``reward_cadence``, ``reward_speed``; ``reward_fall`` is 0).

    With ``w_amplitude > 0`` (``train.py --match stride,cadence,amplitude``) the amplitude's
    closeness term w_amplitude c(e_a), e_a = (amplitude - target_amplitude_m) / scale_amplitude_m,
    joins the mean (its share in ``info["reward_amplitude"]``); with the fourth tactic or the
    amplitude reward on, ``info`` also has ``w_p`` and ``p_control``. The default 0 leaves the
    reward as it was.

    ## Starting State, Episode End, Rendering, Vectorized environment

    As SlipRun-v0. ``gymnasium.make_vec("SlipRun-v1", num_envs=N,
    vectorization_mode="vector_entry_point")`` gives the batched twin.

    ## Arguments

    Keyword arguments (defaults: :class:`~slip_env.env.core.EnvSettingsV1` and
    :class:`~slip_env.env.core.RewardSpecV1`, which these rows restate):

    | argument | default | meaning |
    |---|---|---|
    | participant | "P1" | "P1".."P4", a TOML path, a ``Participant`` or "population" |
    | decision | "step" | "step" or "episode" (hold the first action) |
    | energy_action | True | 4th action component sets E_ref; else E_ref = e_ref_j |
    | e_ref_j | None | E_ref (J) without energy action; None = E* |
    | e_ref_half_span_j | 40.0 | half span h of the energy action around E* (J) |
    | control_filter | 0.25 | share of the gap to the action's controls closed per step, (0, 1] |
    | action_increment | None | None, or s in (0, 1]: the action is the step's change, s a |
    | population | "paper" | with ``participant="population"``: which population, "paper" or "adult" (docs/MODEL.md) |
    | normalize_obs | False | the observation entries that carry a runner's scale in its own units (below) |
    | duration_s | 60.0 | run length (s), (0, 3600] |
    | target_stride_m | None | stride target (m); None = Table 5 experimental mean |
    | target_cadence_hz | None | cadence target (steps/s); None = Table 5 experimental mean |
    | w_stride, w_cadence, w_speed | 1.0 | reward weights, >= 0, not all 0 |
    | scale_stride_m | 0.005 | stride error scale (m) |
    | scale_cadence_hz | 0.02 | cadence error scale (steps/s) |
    | scale_speed_mps | 0.02 | speed error scale (m/s) |
    | w_amplitude | 0.0 | weight of the amplitude's closeness term, >= 0 (0: not rewarded) |
    | scale_amplitude_m | 0.002 | amplitude error scale (m) |
    | target_amplitude_m | None | amplitude target and T_p's reference (m); None = Table 5 experimental mean |
    | init_noise | 0.0 | initial-state perturbation scale in [0, 1] |
    | options | DEFAULT_OPTIONS | the simulator's open modelling choices (``ModelOptions``; its ``potential_tactic`` adds the fourth tactic) |
    | render_mode | None | None, "rgb_array" or "human" (a pygame window: the ``human`` extra) |

    ## Version History

    * v1: what standard RL needs (measured on v0 with SB3's defaults: +319 mm in step mode after
      200k steps; RL Zoo: 6-step episodes, rewards of -4.7e4, value losses of 1.5e9):
      - rewards in (0, 1] with a slope at every error, and a fall that simply ends the episode
        (v0: negative squared errors soft-clipped at term_clip, flat beyond ~10 cm, and a fall
        penalty of about 48,000);
      - the energy action centred on the physical estimate E* with +-40 J (v0: E_min .. E_min +
        300 J, whose neutral action runs about 0.5 m too long);
      - the controls follow the action with a first-order lag (``control_filter``; v0 applies each
        action at once, and with SB3's initial noise 100 % of runs fell within 13 steps);
      - the controls in effect and a coarse stride error in the observation (v0's stride error
        saturates at 10 cm).
      The model, the step, the weights' map, v0's 14 observation entries and the episode ends
      are unchanged. Added later without a new version (off by default, every output unchanged):
      ``participant="population"`` (and its ``population``), ``action_increment``, ``normalize_obs``,
      and the fourth tactic
      (``options.potential_tactic``, a fifth action entry w_p and three observation entries) with
      the amplitude reward (``w_amplitude``, ``scale_amplitude_m``, ``target_amplitude_m``).
    * v0: initial version (kept unchanged, for reproducibility).
    """

    version = 1


__all__ = ["SlipRunEnv", "SlipRunV1Env"]
