"""The lab: linearise the plant, tune the PIDs, and reproduce the seed paper's experiments."""
