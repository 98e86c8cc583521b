"""The root ``decentral`` command: the Typer app and its ``bench`` group, the consoles,
the plug-in loading and :func:`main` (errors, warnings and Ctrl-C as one line each).

Errors decentral raises on purpose are printed as one line on stderr (exit 2 for bad
input, 1 otherwise); ``--debug`` shows the traceback instead, and the traceback of a failed
episode's controller. Warnings are one line each on stderr.

Plug-ins extend the command through three entry-point groups (the core imports none of them):

* ``decentral.cli``: ``NAME = "package.module:register"``, a callable ``register(app)``
  that adds commands to the root :class:`typer.Typer` ``app`` (``decentral train`` comes
  from ``decentral.learned.cli`` this way);
* ``decentral.benchmarks``: ``NAME = "package.module:function"`` becomes
  ``decentral bench NAME``: the function's keyword parameters are its options (plain
  defaults, or ``Annotated[..., typer.Option(...)]`` / ``typer.Argument`` for help and
  names), its docstring its help; the JSON-serialisable dict it returns is printed as JSON,
  a str as text, and None prints nothing (a benchmark that prints as it goes)
  (``decentral bench ikpi`` is ``decentral.controllers.bench:ikpi``);
* ``decentral.exporters``: ``KIND = "package.module:function"`` becomes
  ``decentral export KIND SOURCE FILE``: ``function(source, path)`` writes the file and
  returns what to print (``decentral export onnx sarl sarl.onnx`` is
  ``decentral.learned.policy.export:export_onnx``).

A plug-in that fails to load costs one warning line on stderr; the rest works. Plug-ins
load when :func:`main` runs, not when this module is imported: a spawned worker process
imports the ``decentral`` script again, and must not load them all.

Ctrl-C prints one line (``interrupted: N kept, M to run; rerun the same command to resume``
during or after a sweep) and exits 130.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import json
import re
import signal
import sys
import warnings
from collections.abc import Callable
from typing import Any

import typer
from rich.console import Console
from rich.markup import escape

from decentral.errors import ConfigError, DecentralError, interrupted
from decentral.registry import BENCHMARK_GROUP, CLI_GROUP, Registry, one_line

app = typer.Typer(
    help="Compare centralized and decentralized control of a Husky + Panda mobile manipulator.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
bench_app = typer.Typer(help="Benchmarks that print figures as ratios to a baseline.")
app.add_typer(bench_app, name="bench")
console = Console()
err = Console(stderr=True)
_DEBUG = False  # set by main() from --debug
#: episodes kept and left to run by this command's finished sweep, for Ctrl-C's line
_SWEPT: dict[str, int] = {}


def _say(console_: Console, text: str) -> None:
    console_.print(text, markup=False, highlight=False, soft_wrap=True)


#: ``register(app)`` callables that add commands to the root app: the ``decentral.cli``
#: entry points
CLI_PLUGINS: Registry[Callable[[typer.Typer], None]] = Registry("CLI plug-in", CLI_GROUP)
#: functions that become ``decentral bench NAME``: the ``decentral.benchmarks`` entry points
BENCHMARKS: Registry[Callable[..., dict | str | None]] = Registry("benchmark", BENCHMARK_GROUP)


def _warn(registry: Registry[Any], name: str, exc: BaseException) -> None:
    """One warning line: the plug-in ``name`` of ``registry`` is left out, and why."""
    ep = registry.entry_point(name)
    where = f" ({ep.group} = {ep.value})" if ep is not None else ""
    cause = exc.__cause__ if exc.__cause__ is not None else exc
    _say(err, f"decentral: warning: plug-in {name!r}{where} failed to load and is left out: "
              f"{one_line(cause)}")  # fmt: skip


def _benchmark_command(function: Callable[..., dict | str | None]) -> Callable[..., None]:
    """A ``bench`` command printing what ``function`` returns (a dict as JSON, a str as text,
    None: nothing, the benchmark printed its figures); same options, help."""

    @functools.wraps(function)
    def command(**options) -> None:
        figures = function(**options)
        if isinstance(figures, str):
            _say(console, figures)
        elif figures is not None:
            console.print_json(json.dumps(figures))

    return command


def load_plugins(root: typer.Typer = app, bench: typer.Typer = bench_app) -> None:
    """Add the commands of the ``decentral.cli`` and ``decentral.benchmarks`` entry points
    (see the module docstring); one that fails to load is left out with a warning.

    Args:
        root: the app each ``register(app)`` of :data:`CLI_PLUGINS` is called with.
        bench: the ``bench`` group each of :data:`BENCHMARKS` becomes a command of.
    """
    for name in CLI_PLUGINS.names():
        try:
            CLI_PLUGINS.get(name)(root)
        except Exception as exc:
            _warn(CLI_PLUGINS, name, exc)
    taken = {info.name for info in bench.registered_commands}
    for name in BENCHMARKS.names():
        try:
            if name in taken:
                raise ValueError(f"'bench {name}' exists already")
            function = BENCHMARKS.get(name)
            if not callable(function):
                raise TypeError(f"{BENCHMARKS.entry_point(name).value} is not a function")
            doc = inspect.getdoc(function) or ""
            lead = re.split(r"\n\s*\n|\n(?=(?:Args|Returns|Raises):)", doc, maxsplit=1)[0]
            summary = " ".join(lead.split())  # its first paragraph, before any Args section
            bench.command(name, help=escape(doc), short_help=escape(summary))(
                _benchmark_command(function)
            )
            taken.add(name)
        except Exception as exc:
            _warn(BENCHMARKS, name, exc)


_plugins_loaded = False


def _load_plugins_once() -> None:
    global _plugins_loaded
    if not _plugins_loaded:
        _plugins_loaded = True
        load_plugins()


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    _say(err, "decentral: warning: " + " ".join(str(message).split()))


def _interrupt_line(exc: KeyboardInterrupt) -> str:
    """What Ctrl-C stopped: the counts of a sweep or training that knows them."""
    if getattr(exc, "kept", None) is not None:  # see decentral.errors.interrupted
        return str(exc)
    if _SWEPT:  # after the sweep, e.g. while its report is written
        return str(interrupted(_SWEPT["kept"], _SWEPT["todo"]))
    return "interrupted"


def _interrupt_of(exc: BaseException | None) -> KeyboardInterrupt | None:
    """The Ctrl-C behind ``exc``: typer turns one raised in a command into exit 130."""
    while exc is not None and not isinstance(exc, KeyboardInterrupt):
        exc = exc.__cause__ or exc.__context__
    return exc


def _interrupted(exc: KeyboardInterrupt) -> None:
    with contextlib.suppress(ValueError):  # only the main thread sets handlers
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C while leaving
    _say(err, f"decentral: {_interrupt_line(exc)}")
    sys.exit(130)


def main() -> None:
    """The ``decentral`` command: load the plug-ins once, run the command line, and turn
    decentral's errors, warnings and Ctrl-C into one line each (see the module docstring)."""
    global _DEBUG
    debug = _DEBUG = "--debug" in sys.argv
    if debug:
        sys.argv.remove("--debug")
    _SWEPT.clear()
    try:
        _load_plugins_once()
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning
            app()
    except DecentralError as exc:
        if debug:
            raise
        err.print(f"decentral: error: {exc}", markup=False, highlight=False, soft_wrap=True)
        sys.exit(2 if isinstance(exc, ConfigError) else 1)
    except KeyboardInterrupt as exc:  # outside a command
        _interrupted(exc)
    except SystemExit as exc:
        interrupt = _interrupt_of(exc) if exc.code == 130 else None
        if interrupt is None:
            raise
        _interrupted(interrupt)
