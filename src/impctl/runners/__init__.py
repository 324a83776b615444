"""The runner floor: scenario files, scenario runners, sweeps and maps.

Runners wire the library floor together (robot, controller, simulate, metrics, figures,
animations). Nothing on the library floor imports this package.
"""
