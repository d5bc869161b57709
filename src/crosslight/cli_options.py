"""The controllers' command-line options, generated from their settings models.

:func:`with_controller_options` adds one typer option per field of
:class:`~crosslight.control.options.ControllerOptions` to a command (name, default and help
from the field), so ``run`` and ``compare`` offer the same options with the same defaults,
written once. The command receives them as ``controller_options``: a dict of the values by
field name, built into a validated model by
:func:`~crosslight.control.options.build_options`.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from crosslight.control.options import OptionSpec, option_specs
from crosslight.control.timing import DEFAULT_PED_MAX_WAIT_S

PARAMETER = "controller_options"

# ``--ped-rate`` of ``run`` and ``faults`` (one rate; ``ped_rate_for`` resolves the default)
PedRateOption = Annotated[
    str | None,
    typer.Option(
        help="Pedestrian rate: high, medium, low, none. Default: high (none on vehicle-only "
        "maps; files: the persons of --routes files that hold some)."
    ),
]
# ``--routes`` and ``--counts`` of ``run``, ``compare`` and ``faults``: the user's own demand
RoutesOption = Annotated[
    list[str] | None,
    typer.Option(
        help="Your own SUMO route files for the vehicles (repeat, or comma-separate); "
        "pedestrians at the --ped-rate ratio unless the files hold persons."
    ),
]
CountsOption = Annotated[
    Path | None,
    typer.Option(help="CSV begin,end,edge,count: edge counts routed by SUMO's routeSampler."),
]
# ``--ped-max-wait`` of ``run`` and ``compare``: the shield's bound on a pedestrian's wait
PedMaxWaitOption = Annotated[
    str,
    typer.Option(
        help="Seconds a pedestrian waits at most before the shield serves the crosswalk "
        "whatever the controller proposes (at least 5), or none (no bound)."
    ),
]
PED_MAX_WAIT_DEFAULT = f"{DEFAULT_PED_MAX_WAIT_S:g}"  # the option's default, as typed
Command = TypeVar("Command", bound=Callable[..., Any])


def _parameter(spec: OptionSpec) -> inspect.Parameter:
    if spec.annotation is bool:
        flag = spec.flag if spec.switch_only else f"{spec.flag}/--no-{spec.flag[2:]}"
        info = typer.Option(flag, help=spec.help)
    else:
        info = typer.Option(spec.flag, help=spec.help)
    annotation: Any = spec.annotation
    default = spec.default
    if spec.text:  # e.g. --actions 4|6|8|program: parsed by the model
        annotation, default = str, "program" if default is None else str(default)
    return inspect.Parameter(
        spec.field,
        inspect.Parameter.KEYWORD_ONLY,
        default=default,
        annotation=Annotated[annotation, info],
    )


def option_fields() -> tuple[str, ...]:
    """The parameter names :func:`with_controller_options` adds."""
    return tuple(s.field for s in option_specs() if not s.hidden)


def with_controller_options(command: Command) -> Command:
    """``command`` with every controller option added; it gets their values, by field name,
    as its keyword argument ``controller_options``."""
    own = inspect.signature(command, eval_str=True)
    kept = [p for p in own.parameters.values() if p.name != PARAMETER]
    added = [_parameter(s) for s in option_specs() if not s.hidden]
    names = {p.name for p in added}

    @functools.wraps(command)
    def wrapper(**kwargs: Any) -> Any:
        values = {name: kwargs.pop(name) for name in names}
        return command(**kwargs, **{PARAMETER: values})

    parameters = [*kept, *added]
    wrapper.__signature__ = own.replace(parameters=parameters)  # type: ignore[attr-defined]
    wrapper.__annotations__ = {p.name: p.annotation for p in parameters}
    return wrapper  # type: ignore[return-value]


def given_options(ctx: typer.Context) -> set[str]:
    """Parameters the user gave on the command line (not left at their defaults)."""
    source = ctx.get_parameter_source
    return {k for k in ctx.params if getattr(source(k), "name", "DEFAULT") != "DEFAULT"}
