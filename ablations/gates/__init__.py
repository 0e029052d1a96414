"""Pass/fail over a store: threshold bars (check, proposed bars) and the baseline comparison."""
