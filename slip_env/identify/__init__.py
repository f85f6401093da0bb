"""Identify a runner's SLIP parameters from a treadmill trial (paper section 4.1, Eq. 11).

Input: a CSV with one row per sample, uniformly sampled at >= 200 Hz, columns (extra ones ignored)
``time_s, grf_x_n, grf_y_n, cop_x_m, cog_x_m, cog_y_m`` (s, N, N, m, m, m): the ground reaction
force on the runner (x forward, y up), the centre of pressure along the belt and the centre of
gravity, in the treadmill (laboratory) frame, y = 0 on the belt (:mod:`.trial` reads and checks
it, each column within its physical range ``trial.COLUMN_RANGES``; :mod:`.synthetic` documents
the frame and writes such trials from the simulator).

A lab's own files (forces and markers: Fukuchi et al. 2017 text, delimited text with a column map,
OpenSim ``.mot``/``.trc``, C3D) are read by :mod:`.readers` and turned into those columns, the
centre of gravity found by one of the methods of :mod:`.cog` (``pelvis``, ``grf``, ``columns``).

Pipeline (:func:`identify`; the stages are :mod:`.stances`, :mod:`.fit`, :mod:`.gait`):

1. 4th-order zero-lag Butterworth low-pass at 20 Hz (``scipy.signal.butter`` + ``sosfiltfilt``) of
   the forces and the COG (section 4.1, ref. [27]).
2. Stance where the filtered resultant GRF >= 50 N (section 4.1). A *complete step* is a stance
   that starts and ends inside the record; fewer than 10 is an error. The runner must run towards
   +x (:func:`.stances.check_running_direction`: the horizontal GRF brakes, then propels): a trial
   whose x axis runs backwards is refused (fitted, a 30 s synthetic P1 trial mirrored in x gives
   k +16.8 % and c +73 % with R^2 0.986).
3. Belt frame: ``x_belt = x + v_b t`` (v_b = belt speed, default v_ref), where the foot is still
   during stance, as in the simulator. The frame is checked first (:func:`.pipeline.check_frame`):
   on a treadmill the COG stays in place (mean speed at most 0.25 m/s, or a quarter of v_b), over
   ground (v_b = 0) it advances; positions already in the belt frame read with a belt speed would
   give a runner of twice the stride and speed, and are refused. The COP is only trusted inside the stance (it is undefined
   in flight, and the 50 N stance of the filtered force starts a few ms before the real contact):
   it is filtered per stance over the samples ``edge_trim_s`` = 30 ms inside the 50 N crossings and
   held constant from there to the stance edges.
4. Leg: ``l(t) = |COG - COP|``, ``u = (COG - COP) / l``, ``l' = u . (COG' - COP')``, leg force
   ``f_grf = GRF . u`` (the GRF along the leg).
5. Eq. 11 by linear least squares over all stances: ``f_grf = k L0 - k l - c l' + f_push P(t)``,
   linear in (k L0, k, c, f_push); P(t) = 1 from maximum compression (l' = 0) to take-off. With
   ``solver="bounded"`` (default) the solution is held to k, c, k L0 >= 0 (``scipy.optimize.lsq_linear``,
   only when the unconstrained one breaks a bound; the active bounds are reported); ``"lstsq"``
   refuses a non-physical fit instead. ``bootstrap`` > 0 adds percentile intervals over stances.

   *Push-off term*: Eq. 4's f_push. The simulator's runners push with f_in = 180-585 N in steady
   state; without the term (``push_term=False``, Eq. 11 as printed) the fit of a synthetic trial
   gives c < 0 (P1: -0.98 N s/m), i.e. it cannot represent the runner.

   *Filter-matched model* (``filter_model=True``): the measured force is low-passed, so the model
   force is too. The raw model force is ``S(t) [k (L0 - l) - c l' + f_push P(t)] u`` with S the
   contact indicator; the force jumps at touchdown (to -c l'), at maximum compression (by f_push)
   and at take-off (to 0), and the 20 Hz filter smears each jump over about +-25 ms. Each regressor
   (``S u``, ``-S l u``, ``-S l' u``, ``S P u``) goes through the same zero-lag filter and is projected
   on u, so filtered data are compared with the filtered model; the fit stays linear. Contact S is
   where l <= the fitted L0 (``contact_rule="leg_length"``: the SLIP's own touchdown and take-off
   condition), iterated from the 50 N stance until the contact samples repeat. Measured on the
   noise-free synthetic trials (``benchmarks/bench_identify.py``): Eq. 11 with the raw model on the
   filtered force (``filter_model=False``, samples 30 ms away from the stance edges) misses c by
   -42 to -53 % and k by -0.8 to -4.1 %; contact = the 50 N stance misses c by -1.2 to -4.8 %; the
   default stays within 0.61 % (the rest is the 20 Hz filtering of the COG, whose acceleration
   jumps at the same instants: with the raw COG the error is below 0.07 %).
6. Mass: ``--mass`` or the mean filtered vertical GRF over whole cycles (first to last complete
   touchdown) / g.
7. Initial apex state: theta0 from touchdown geometry (the leg angle where l falls to the fitted
   L0, else at the 50 N crossing), vx0 and y0 the mean apex speed and height of the flights. The apex
   speed per ``config.apex_speed``: ``cog`` the slope of the COG's x over the flight's middle,
   ``impulse`` the centre of mass's flight speed from the horizontal GRF
   (:func:`.gait.impulse_speeds`; a marker COG is not the centre of mass in flight), ``auto``
   (default) ``cog`` unless its apex speed is below the COG's mean speed, then ``impulse``.
8. Targets, with the simulator's definitions (``slip_env.model.kernel.post_stance``): stride = distance
   between consecutive landing points (belt frame), cadence = 1 / time between consecutive
   touchdowns, amplitude per ``ModelOptions.amplitude`` (default half the highest-minus-lowest COG
   height of the step); mean and SD (ddof 1).
9. Goodness of fit: R^2 of Eq. 11 and the residual RMS (N).

Output (:func:`to_participant`, written by ``python -m slip_env identify``): a participant TOML
(:func:`slip_env.model.participants.save_participant`) with the identified
parameters, base gains of the paper's participant nearest in mass (Table 3, named in
``base_gains_source``), ``table4_weights = (1, 1, 1)``, ``table4_e_ref_j`` = the measured mean flight
energy (so the energy tactic holds the measured energy), ``f_in0_n`` = the identified f_push and
``[experiment]`` = the measured targets.

Optional refinement by simulation (``identify --refine simulate``, :mod:`.simfit`): from that fit, the
k, c, L0, f_push and theta0 whose simulated step reproduces the measured stride, cadence, amplitude
and stance GRF curve.
"""

from .config import APEX_SPEEDS, CONTACT_RULES, DEFAULT_CONFIG, IdentificationError, IdentifyConfig
from .fit import check_physical
from .pipeline import Diagnostics, Identification, identify, nearest_participant, to_participant, toml_comment
from .trial import MIN_RATE_HZ, REQUIRED_COLUMNS, read_trial, validate_trial

__all__ = ["APEX_SPEEDS", "CONTACT_RULES", "DEFAULT_CONFIG", "IdentificationError", "IdentifyConfig", "check_physical", "Diagnostics",
           "Identification", "identify", "nearest_participant", "to_participant", "toml_comment", "MIN_RATE_HZ",
           "REQUIRED_COLUMNS", "read_trial", "validate_trial"]
