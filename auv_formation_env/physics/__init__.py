"""The vehicle physics: the compiled 6-DOF model, thrust allocation, vehicle parameters and presets, the T200
thruster table and the paper's disturbance. Nothing here knows of a scenario, an env or RL (docs/model.md)."""
