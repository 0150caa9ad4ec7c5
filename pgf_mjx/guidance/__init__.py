"""The PGF guidance layer over the simulator: belief maps, batched A*, Directional Frontier Allocation,
the hierarchical state machine, the composite reward, the 53-dim observation, the curriculum, the
rule-based PID controller and the env that puts them together (`PGFEnv`). Imports only `sim`."""
