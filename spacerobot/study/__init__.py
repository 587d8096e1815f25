"""Studies: config, one case end to end, metrics, figures, comparison, output rule, batches, the run CLI."""
