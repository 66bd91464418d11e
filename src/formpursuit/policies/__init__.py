"""Defender policies: what decides the shape rates ``theta'`` (or planar inputs) from an observation.

``base`` is the interface, ``baselines`` the hand-designed policies, ``actor`` the learned actor run with
numpy, ``expert`` and ``cost`` the PSO-based MPC expert, ``scaled`` the wrapper that runs a policy made in
one world in a similar one, and ``registry`` builds any of them by name.  Depends on ``world`` and
``settings``; never on the simulator.
"""
