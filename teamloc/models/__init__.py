"""teamloc.models: MJCF robot models and programmatic scene building with mujoco.MjSpec."""
