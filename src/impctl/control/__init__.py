"""Controllers: robot-agnostic policies that produce torques and impulse requests.

Controllers follow the protocol of :mod:`impctl.hybrid` and never import the simulator.
"""
