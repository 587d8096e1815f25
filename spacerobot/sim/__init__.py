"""Simulation: RK4, the Python reference loop and the compiled C loop."""

from .reference import *  # noqa: F401,F403  (the old spacerobot.sim)
