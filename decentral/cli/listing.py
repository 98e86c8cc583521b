"""``decentral list``: what is registered (controllers, conditions, observation sets, scenarios)."""

from __future__ import annotations

from rich.table import Table

from decentral.cli.root import app, console
from decentral.errors import ConfigError
from decentral.registry import CONDITION_GROUP, CONTROLLER_GROUP


@app.command("list")
def list_() -> None:
    """Show registered controllers, conditions, observation sets and scenarios."""
    from decentral.control.observability import OBSERVATION_SETS
    from decentral.control.specs import available_controllers, declared_runs
    from decentral.experiments.scenario import available_scenarios
    from decentral.faults.conditions import available_conditions, get_condition

    table = Table(title=f"controllers (entry points '{CONTROLLER_GROUP}')")
    table.add_column("name")
    table.add_column("import path")
    table.add_column("runs (NAME@RUN)")
    for name, path in sorted(available_controllers().items()):
        table.add_row(name, path, ", ".join(f"@{r}" for r in declared_runs(name)))
    console.print(table)
    table = Table(title=f"conditions (entry points '{CONDITION_GROUP}'; compose with '+')")
    table.add_column("name")
    table.add_column("what happens")
    for name in available_conditions():
        try:
            description = get_condition(name).description
        except ConfigError as exc:  # a plug-in that fails to load: say so, list the rest
            description = f"(fails to load: {exc})"
        table.add_row(name, description)
    console.print(table)
    table = Table(title="observation sets")
    table.add_column("name")
    table.add_column("per agent")
    for name, obs in OBSERVATION_SETS.items():
        table.add_row(name, "; ".join(f"{a}: {', '.join(s)}" for a, s in obs.signals.items()))
    console.print(table)
    console.print("scenarios: " + ", ".join(available_scenarios()))
