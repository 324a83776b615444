"""Swing-up controllers of Chapters 2–3.

Holding, energy pumping, rest to rest, Xin–Kaneda storage functions and their impulsive
alternation. Controllers follow the protocol of :mod:`impctl.hybrid` and never import the simulator.
"""
