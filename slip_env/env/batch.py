"""N runners' kernel arrays and the compiled step shared by the single and the vector env
(:class:`RunnerBatch`), and the draw of an episode's initial apex (:func:`initial_apex`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..model import kernel as K
from ..model.participants import INIT_NOISE_HALF_WIDTHS, Participant
from ..strategy import controls_from_action, weight_from_action
from .indices import C_EACT, C_ELOW, C_EREF, C_ESPAN, NC
from .schema import NCTL
from .runner import RunnerConfig
from .step import post_step, pre_step, reset_obs
from .validation import check_init_noise


# --------------------------------------------------------------------------- batch of runners
@dataclass(frozen=True)
class RowUpdate:
    """What a reset writes into some rows of a :class:`RunnerBatch` (:meth:`RunnerBatch.prepare`):
    their new configs with their parameter and config rows, and/or their new init_noise; None keeps
    the rows' own."""

    rows: np.ndarray
    configs: list[RunnerConfig] | None
    params: np.ndarray | None
    cfgs: np.ndarray | None
    init_noise: np.ndarray | None


def initial_apex(p: Participant, init_noise: float, rng: np.random.Generator) -> tuple[float, float, float]:
    """An episode's initial apex ``(theta0 (rad), vx0 (m/s), y0 (m))``: the participant's (Table 2),
    perturbed for ``init_noise`` > 0 by U(-1, 1) draws of ``rng`` (three, in that order) times
    ``init_noise`` times :data:`INIT_NOISE_HALF_WIDTHS`. With ``rng = numpy.random.default_rng(s)``
    it is the apex an env row seeded with ``s`` starts from (for a given, not drawn, runner)."""
    theta0, vx0, y0 = p.theta0_rad, p.vx0_mps, p.y0_m
    if init_noise > 0.0:
        hw = INIT_NOISE_HALF_WIDTHS
        u = rng.uniform(-1.0, 1.0, size=3)
        theta0 = theta0 + math.radians(hw["theta0_deg"]) * init_noise * u[0]
        vx0 = vx0 + hw["vx0_mps"] * init_noise * u[1]
        y0 = y0 + hw["y0_m"] * init_noise * u[2]
    return theta0, vx0, y0


class RunnerBatch:
    """N runners' kernel arrays and the compiled step shared by the single and vector envs.

    ``step(actions, active)`` runs: ``pre_step`` (action -> gains, E_ref), one
    ``kernel.step_batch_serial`` call (update_controls then simulate_step for every active
    row, as ``kernel.run_one`` does; ``kernel.step_batch``, the same over numba's threads, where
    :attr:`threaded`), ``post_step`` (reward, flags, info, observation).
    """

    def __init__(self, configs: Sequence[RunnerConfig], init_noise: Sequence[float]):
        n = len(configs)
        self.n = n
        self.threaded = False
        """Step the rows over numba's threads (the rows are independent: the same results)."""
        self.configs = list(configs)
        self.init_noise = np.array([check_init_noise(x) for x in init_noise], dtype=np.float64)
        self.params = np.zeros((n, K.NP))
        self.states = np.zeros((n, K.NS))
        self.records = np.zeros((n, K.NR))
        self.cfgs = np.zeros((n, NC))
        self.ctls = np.zeros((n, NCTL))
        versions = {c.version for c in self.configs}
        if len(versions) != 1:
            raise ValueError(f"a batch runs one env version, got {sorted(versions)}")
        self.version = versions.pop()
        layouts = {(c.action_dim, c.obs_dim) for c in self.configs}
        if len(layouts) != 1:
            raise ValueError("a batch's runners share one action and observation layout (the same options and "
                             "amplitude settings)")
        self.action_dim, self.obs_dim = layouts.pop()
        self.amplitude = self.configs[0].amplitude_on
        self.obs = np.zeros((n, self.obs_dim), dtype=np.float32)
        self.acts = np.zeros((n, NCTL))
        self.goal = np.zeros((n, NCTL))
        self.obs_scale: np.ndarray | None = None
        self._compiled = False  # (the compile notice checked: see _before_first_run)
        for i, cfg in enumerate(self.configs):
            self.set_config(i, cfg)

    def set_config(self, i: int, cfg: RunnerConfig) -> None:
        if hasattr(self, "version") and cfg.version != self.version:
            raise ValueError(f"a batch runs one env version ({self.version}), got a v{cfg.version} runner")
        if hasattr(self, "obs_dim") and (cfg.action_dim, cfg.obs_dim) != (self.action_dim, self.obs_dim):
            raise ValueError("a batch's runners share one action and observation layout")
        self.configs[i] = cfg
        self.params[i] = cfg.params()
        self.cfgs[i] = cfg.cfg()
        self._set_scale(i, cfg)

    def _set_scale(self, i: int, cfg: RunnerConfig) -> None:
        """Row i's observation factors (``normalize_obs``; RunnerConfig.obs_scale), or none."""
        f = cfg.obs_scale()
        if f is None:
            if getattr(self, "obs_scale", None) is not None:
                self.obs_scale[i] = 1.0
            return
        if getattr(self, "obs_scale", None) is None:
            self.obs_scale = np.ones((self.n, self.obs_dim))
        self.obs_scale[i] = f

    def _normalize(self, rows: np.ndarray) -> None:
        """Rescale the observations of ``rows`` (``normalize_obs``), kept in the observation box."""
        if getattr(self, "obs_scale", None) is None:
            return
        from .schema import OBS_HIGH64, OBS_LOW64

        d = self.obs_dim
        self.obs[rows] = np.clip(self.obs[rows] * self.obs_scale[rows], OBS_LOW64[:d], OBS_HIGH64[:d])

    def prepare(self, rows: np.ndarray, configs: Sequence[RunnerConfig] | None = None,
                init_noise: Sequence[float] | None = None) -> "RowUpdate":
        """New configs and/or init_noise for ``rows`` (one per row, in order; None keeps the rows'),
        checked (one env version, noise in [0, 1]) and turned into the rows' arrays. Changes
        nothing: :meth:`apply` writes it, and cannot fail, so a reset is all or nothing."""
        rows = np.asarray(rows, dtype=np.int64)
        params = cfgs = noise = None
        if configs is not None:
            configs = list(configs)
            for cfg in configs:
                if cfg.version != self.version:
                    raise ValueError(f"a batch runs one env version ({self.version}), got a v{cfg.version} runner")
                if (cfg.action_dim, cfg.obs_dim) != (self.action_dim, self.obs_dim):
                    raise ValueError("a batch's runners share one action and observation layout")
            params = np.array([c.params() for c in configs]).reshape(len(rows), K.NP)
            cfgs = np.array([c.cfg() for c in configs]).reshape(len(rows), NC)
        if init_noise is not None:
            noise = np.array([check_init_noise(x) for x in init_noise], dtype=np.float64).reshape(len(rows))
        return RowUpdate(rows, configs, params, cfgs, noise)

    def apply(self, update: "RowUpdate") -> None:
        """Write an update made by :meth:`prepare` into its rows."""
        rows = update.rows
        if update.configs is not None:
            for i, cfg in zip(rows, update.configs):
                self.configs[i] = cfg
            self.params[rows] = update.params
            self.cfgs[rows] = update.cfgs
            for i, cfg in zip(rows, update.configs):
                self._set_scale(int(i), cfg)
        if update.init_noise is not None:
            self.init_noise[rows] = update.init_noise

    def _before_first_run(self) -> None:
        """The one line that says numba compiles the step (a cold cache), before the first reset or
        step: constructing a batch compiles little, so a command that checks its settings by
        making an env says nothing."""
        if not self._compiled:
            K.COMPILE_NOTICE.before(K.step_batch if self.threaded else K.step_batch_serial)
            self._compiled = True

    def reset_rows(self, rows: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Put ``rows`` at their initial apex (Table 2, perturbed by init_noise with the rows'
        generators ``rngs``, one per row in order) with nominal controls; fills their obs. A
        population row (``participant="population"``) first draws its new runner from its generator."""
        self._before_first_run()
        rows = np.asarray(rows, dtype=np.int64)
        for i, rng in zip(rows, rngs):
            if self.configs[i].population:  # a new runner first, from the row's generator
                self.set_config(i, self.configs[i].draw(rng))
            p = self.configs[i].participant
            theta0, vx0, y0 = initial_apex(p, float(self.init_noise[i]), rng)
            K.init_state(self.params[i], p.k_n_per_m, theta0, p.f_in0_n, 0.0, y0, vx0, self.states[i])
        self.records[rows] = 0.0
        reset_obs(self.params, self.states, self.cfgs, self.ctls, rows, self.obs)
        self._normalize(rows)

    def step(self, actions: np.ndarray, active: np.ndarray, info: np.ndarray) -> None:
        """Advance the active rows by one running step; ``actions`` (N, 3 or 4) float64 (finite),
        ``info`` (N, NI) output. Observations are left in ``self.obs``."""
        if not self._compiled:
            self._before_first_run()
        self.acts[:, : actions.shape[1]] = actions
        pre_step(self.params, self.states, self.cfgs, self.acts, self.ctls, self.goal, active)
        status = (K.step_batch if self.threaded else K.step_batch_serial)(self.params, self.states, self.records, active)
        post_step(self.params, self.states, self.records, self.cfgs, self.ctls, status, active, self.obs, info)
        self._normalize(np.flatnonzero(active))

    def controls(self, actions: np.ndarray) -> np.ndarray:
        """(N, 4) array of the (w_k, w_theta, w_f, E_ref) each row's action (N, 3 or 4) maps to;
        (N, 4 + n) with the weights of the n further tactics after E_ref (w_p with the fourth)."""
        acts = np.zeros((self.n, NCTL))
        acts[:, : actions.shape[1]] = actions
        nt = self.configs[0].options.n_tactics
        out = np.zeros((self.n, nt + 1))
        for i in range(self.n):
            c = self.cfgs[i]
            controls_from_action(acts[i], c[C_ELOW], c[C_ESPAN], c[C_EREF], c[C_EACT] == 1.0, out[i])
            first = 4 if c[C_EACT] == 1.0 else 3  # the action's entry of the fourth tactic
            for j in range(3, nt):
                out[i, j + 1] = weight_from_action(acts[i, first + j - 3])
        return out
