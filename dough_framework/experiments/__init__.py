"""The paper's experiments as sweeps, and the progress of a sweep."""
