"""The Synthetic-Wheel Biped (Chapter 6).

Symmetric-gait feedback linearisation, braking impulses, leg interchange and push recovery.
"""
