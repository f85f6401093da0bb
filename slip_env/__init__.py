"""SlipRun: the SLIP + motion-tactics running model of Kitagawa et al. (Appl. Sci. 2025,
15(6), 3221) as a validated fast simulator and the Gymnasium environments ``SlipRun-v0`` and
``SlipRun-v1``."""

from .model.options import DEFAULT_OPTIONS, STATUS_NAMES, ModelOptions
from .model.participants import PARTICIPANTS, GaitStats, Participant, get_participant, load_participant
from .simulate import RunResult, Summary, simulate, simulate_batch
from .strategy import Strategy
from .model.tactics import Tactic, register_tactic
from .env import SlipRunEnv, SlipRunV1Env, SlipRunV1VectorEnv, SlipRunVectorEnv

__all__ = [
    "DEFAULT_OPTIONS", "STATUS_NAMES", "ModelOptions", "PARTICIPANTS", "GaitStats", "Participant",
    "get_participant", "load_participant", "RunResult", "Summary", "simulate", "simulate_batch", "Strategy",
    "Tactic", "register_tactic",
    "SlipRunEnv", "SlipRunVectorEnv", "SlipRunV1Env", "SlipRunV1VectorEnv",
]
__version__ = "0.1.0"
from .env.registration import register_envs as _r; _r()  # noqa: E402,E702  (SlipRun-v0)
