"""From results to conclusions: statistics, claims, tables, plots, reports."""
