"""A toy fifth tactic, defined here in the test suite alone: the push-off force from the speed
error, ``f_in(i+1) = f_in(i) + w_s K_s e_v(i)``. It combines a signal and an actuator the model
already has, so no package file knows about it; importing this module registers it once."""

from slip_env.model.tactics import Tactic, register_tactic

TOY_NAME = "push_off_from_speed"
TOY_BASE_GAIN_N_PER_MPS = 40.0
"""K_s (N per m/s): a speed error of 0.05 m/s changes the push-off by 2 N per step."""

TOY = register_tactic(Tactic(TOY_NAME, "w_s", "speed_error", "push_off_force",
                             lambda p, options: TOY_BASE_GAIN_N_PER_MPS,
                             description="push-off force from the speed error (a test's toy tactic)"))
