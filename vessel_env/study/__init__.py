"""Studies of trained policies: evaluation scenarios, recordings, statistics, the reproduction and its report."""
