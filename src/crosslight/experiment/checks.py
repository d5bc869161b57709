"""Checks of a single run before any work starts (README, "Command line"): options that
do not apply to the controller or the scenario, the policy files, the paths to be written,
the scenario cache, and a finished run that would be overwritten. ``compare``'s checks are
in :func:`crosslight.experiment.plan.make_plan`."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Final

from crosslight.errors import ConfigError, CrosslightError
from crosslight.experiment import store
from crosslight.experiment.runner import RunSettings, job_damage, run_dir
from crosslight.scenarios.base import PedRate
from crosslight.scenarios.user_demand import UserDemand, check_route_files

# compare's pedestrian rates unless told: the paper's three (section V)
DEFAULT_PED_RATES: Final[tuple[PedRate, ...]] = (PedRate.HIGH, PedRate.MEDIUM, PedRate.LOW)


def ped_rate_for(
    scenario: str, given: str | PedRate | None, user: UserDemand | None = None
) -> PedRate:
    """The pedestrian rate of a run: ``given``, or by default ``high`` (``none`` on a
    vehicle-only map, ``files`` when the user's route files hold persons); a rate other than
    ``none`` on a vehicle-only map is refused, and so is a generated rate beside persons of
    the route files (:func:`ped_rates_for`)."""
    rates = None if given is None else [given]
    return ped_rates_for(scenario, rates, user, default=(PedRate.HIGH,), flag="--ped-rate")[0]


def ped_rates_for(
    scenario: str,
    given: Sequence[str | PedRate] | None,
    user: UserDemand | None = None,
    *,
    default: tuple[PedRate, ...] = DEFAULT_PED_RATES,
    flag: str = "--ped-rates",
) -> tuple[PedRate, ...]:
    """The pedestrian rates of a study (or of a run, one rate), checked before any work.

    The persons of the user's route files are the pedestrians (none are generated), so
    they make one rate, ``files``: a pedestrian rate of the paper would run the same people
    again under another name. ``files`` without persons in the route files is refused."""
    from crosslight.scenarios.registry import no_pedestrians_why

    why = no_pedestrians_why(scenario)
    rates = (
        None
        if given is None
        else tuple(dict.fromkeys(r if isinstance(r, PedRate) else PedRate.parse(r) for r in given))
    )
    if rates == ():
        raise ConfigError(f"{flag} is empty")
    if why:
        if rates is None:
            return (PedRate.NONE,)
        if rates != (PedRate.NONE,):
            raise ConfigError(
                f"{scenario} is vehicle-only ({why}): use {flag} none, or leave {flag} out"
            )
        return rates
    persons = user is not None and user.holds_persons
    if persons:
        if rates is None or rates == (PedRate.FILES,):
            return (PedRate.FILES,)
        raise ConfigError(
            f"the --routes files hold persons, and they are the pedestrians (none are "
            f"generated): leave {flag} out (or give {flag} files); a pedestrian rate applies "
            "to generated pedestrians only"
        )
    if rates is None:
        return default
    if PedRate.FILES in rates:
        raise ConfigError(
            f"{flag} files takes the pedestrians from --routes files that hold persons "
            "(<person>, <personFlow>), and there are none: give high, medium, low or none"
        )
    return rates


def check_cache_writable() -> None:
    """The scenario cache must be writable before anything is built into it."""
    from crosslight.scenarios.base import cache_root

    try:
        store.ensure_writable_folder(cache_root(), "the scenario cache")
    except CrosslightError as exc:
        raise ConfigError(f"{exc} (or set CROSSLIGHT_CACHE to one)") from None


def check_run_inputs(settings: RunSettings, out_root: Path) -> None:
    """Check a single run before any work (README, "Command line"), writing nothing: the
    controller takes the options given, the policy files can be read and written, the
    output folder and the scenario cache are writable."""
    from crosslight.control.registry import controller_learns

    if not controller_learns(settings.controller):
        for flag, given in (
            ("--train-days", settings.train_days > 0),
            ("--load-policy", settings.load_policy is not None),
            ("--save-policy", settings.save_policy is not None),
        ):
            if given:
                raise ConfigError(
                    f"{flag} applies only to learning controllers (maql, marl), not to "
                    f"{settings.controller}: leave {flag} out"
                )
    if settings.load_policy is not None:
        path = settings.load_policy
        if not path.is_file():
            raise ConfigError(f"--load-policy {path} not found: give a policy file (.npz)")
        try:
            path.open("rb").close()
        except OSError as exc:
            raise ConfigError(f"--load-policy {path} is unreadable ({exc.strerror})") from None
    if settings.save_policy is not None:
        store.ensure_writable_file(settings.save_policy, "--save-policy")
    store.check_writable_folder(out_root)
    check_cache_writable()
    check_user_demand(settings.scenario, settings.user_demand)


def check_user_demand(scenario: str, user: UserDemand | None) -> None:
    """The user's route files against the scenario's network, before any run starts."""
    if user is None or not user.routes:
        return
    from crosslight.scenarios.registry import get_source

    check_route_files(get_source(scenario).network(), user)


def check_random_demand(
    scenario: str, ped_rate: PedRate, seed: int, duration_s: int, user: UserDemand | None
) -> None:
    """A network file's random demand for the first run, made before any run starts (it is
    cached: that run reuses it). A network that yields no vehicle trip is then refused once,
    with the fix, instead of failing every run of a study one by one."""
    from crosslight.scenarios.base import DemandSpec
    from crosslight.scenarios.registry import get_source, is_net_file

    if not is_net_file(scenario) or user is not None:  # the user's own: checked above
        return
    get_source(scenario).materialise(DemandSpec(ped_rate, seed, duration_s))


def existing_run_note(settings: RunSettings, out_root: Path, *, force: bool) -> str:
    """Refuse to overwrite a finished run without ``force``; return a note to show when a
    run found on disk is redone (damaged, or ``force``), else ""."""
    damage = job_damage(out_root, settings)
    if not damage:
        if not force:
            raise ConfigError(
                f"run {settings.run_id} is already finished in {run_dir(out_root, settings)}: "
                "add --force to run it again (its files are replaced), or give another --out"
            )
        return f"note: running {settings.run_id} again (--force)"
    if damage != "not run yet":
        return f"note: redoing run {settings.run_id}: {damage}"
    return ""
