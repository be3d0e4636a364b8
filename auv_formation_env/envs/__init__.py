"""Running a task: the batched simulator, the observation, reward and termination kernels, the options,
``FormationTask`` and the front ends over it (PettingZoo, Gymnasium, the SB3 VecEnv), the ladder, rollouts
and rendering (docs/usage.md)."""
