"""Pure formulas, one module per published model (no loops over time, no I/O)."""
