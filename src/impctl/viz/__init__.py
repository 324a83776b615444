"""Drawing: figures (matplotlib) and browser animations (meshcat); reads Trajectories only."""
