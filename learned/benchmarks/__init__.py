"""The learned controllers' benchmarks (``decentral bench``)."""
