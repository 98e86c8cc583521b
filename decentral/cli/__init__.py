"""``decentral``: list, run, sweep, report, bench, export -- and what plug-ins add.

One module per command group; importing this package registers every built-in command on
:data:`app` (see :mod:`decentral.cli.root` for errors, plug-ins and Ctrl-C). Plug-ins load
when :func:`main` runs, not on import.
"""

from __future__ import annotations

from decentral.cli import (  # noqa: F401  (each module registers its commands)
    bench,
    docs_cmd,
    episodes,
    export,
    listing,
    reporting,
    sweeping,
)
from decentral.cli.export import EXPORTERS
from decentral.cli.root import BENCHMARKS, CLI_PLUGINS, app, bench_app, load_plugins, main
from decentral.cli.tables import summary_lines
from decentral.registry import BENCHMARK_GROUP, CLI_GROUP, EXPORT_GROUP

__all__ = [
    "BENCHMARKS",
    "BENCHMARK_GROUP",
    "CLI_GROUP",
    "CLI_PLUGINS",
    "EXPORTERS",
    "EXPORT_GROUP",
    "app",
    "bench_app",
    "load_plugins",
    "main",
    "summary_lines",
]
