"""Learning: the actor-critic networks, the MAPPO math and trainer (adapted from Brax PPO), RND and the
checkpoints. Trains any env of the `pgf_mjx.sim.env.Env` contract; imports `sim` and `guidance`."""
