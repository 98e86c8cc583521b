"""The observability study: how much must each agent see, on MPE / SISL tasks."""
