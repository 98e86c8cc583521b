"""Faults as declarations: conditions, their written form, faults in time, what stays reachable."""
