"""Simulation: robot state, observations, backends, rewards and the locomotion environment.

Import the modules themselves (``quadgen.sim.env``, ``quadgen.sim.config``, ...): the package
imports nothing, so reading a config (``quadgen.sim.config``) loads neither torch nor MuJoCo.
"""
