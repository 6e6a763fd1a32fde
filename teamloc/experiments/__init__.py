"""teamloc.experiments: paper reproductions, real-data evaluation and the sweep runner."""
