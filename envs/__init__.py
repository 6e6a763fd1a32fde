"""teamloc.envs: gymnasium environments over the simulated team."""
