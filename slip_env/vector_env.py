"""``slip_env.vector_env:SlipRunVectorEnv``: SlipRun-v0's registered vector entry point, kept as it
was registered so that recorded env specs still resolve. The class is :mod:`slip_env.env.vector`'s."""

from .env.vector import SlipRunVectorEnv

__all__ = ["SlipRunVectorEnv"]
