"""Robot models (planar, DH, presets), rotations and trajectories, usable without blocks."""
