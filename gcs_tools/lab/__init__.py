"""The lab: linearise the plant, tune the PIDs, and reproduce the paper's experiments."""
