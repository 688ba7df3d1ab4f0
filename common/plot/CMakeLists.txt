# luxrl_plot: PNG curves from metrics.csv (issue 16). Filled in by its author.
