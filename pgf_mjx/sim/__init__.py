"""The simulator: arenas (MJCF), MJX physics of the robots, lidar and field of view, the scripted
evader and the pure `reset`/`step` env (`PursuitEnv`). Imports nothing else of the package."""
