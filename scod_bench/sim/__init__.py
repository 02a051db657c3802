"""Simulation layer: procedural homes, the Fetch environment and a simulator session.

``layout`` and ``start`` are pure geometry (no simulator import); ``env``,
``assets`` and ``session`` need SAPIEN + ManiSkill (the ``[sim]`` extra).
"""
