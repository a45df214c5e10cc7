r"""A user's own problem from a file: :func:`load_problem` reads a TOML file into a :class:`SWMMEnv`.

A problem file names the network, the controlled links, links held at fixed settings and the
objective, one ``[[objective]]`` table per term (``term`` names a public term of
:mod:`stormbo.objectives`, the other keys are its keyword arguments)::

    inp = "my_network.inp"            # relative to this file, or "pystorms:NAME"
    controls = ["OR1", "W2"]
    fixed = { P1 = 1.0 }              # optional
    name = "my network"               # optional (default: the file's name)

    [[objective]]
    term = "FlowExceedance"
    link = "C7"
    threshold = 2.0

    [[objective]]
    term = "Flooding"
    node = "J3"
    weight = 1e3

    [policy]                          # optional: a controller tuned instead of held settings
    name = "constant-flow"            # a name of stormbo.control.POLICIES
    heads = [0.5, 5.0]                # its options (keyword arguments)

Everything is checked before any simulation, against the ``.inp`` itself (ids of links,
nodes and pollutants); the first problem found is a :class:`ProblemError` that names the file,
the table (``objective[2]``: the second ``[[objective]]`` table, counted from 1) and the key.
"""

from __future__ import annotations

import inspect
import math
import os
import re
import tomllib
import typing
from pathlib import Path
from typing import Any

from stormbo import objectives
from stormbo.engine.errors import SimulationError
from stormbo.engine.inp import Network, read_network, resolve_inp
from stormbo.envs.checks import check_reading, check_settable, did_you_mean
from stormbo.envs.swmm import SWMMEnv
from stormbo.objectives import Term
from stormbo.scenarios.problem_rain import rain_and_dates

__all__ = ["ENV_KEYS", "KEYS", "ProblemError", "keys_markdown", "load_problem", "problem_terms"]

#: The top-level keys of a problem file: ``key -> (required, what it holds)``.
KEYS = {
    "inp": (True, "the .inp path (relative to the file) or 'pystorms:NAME'"),
    "controls": (True, "a list of link ids"),
    "objective": (True, "[[objective]] tables"),
    "fixed": (False, "a table {link id = setting}"),
    "name": (False, "a name for tables and plots"),
    "policy": (False, "a [policy] table: name = a policy of stormbo.control.POLICIES, then its options"),
    "storm": (False, "a [storm] table: the rain of the runs, a design storm, an event CSV or an ensemble CSV"),
    "start": (False, "the simulation's start, 'MM/DD/YYYY HH:MM[:SS]' (START_DATE, START_TIME)"),
    "end": (False, "the simulation's end, 'MM/DD/YYYY HH:MM[:SS]' (END_DATE, END_TIME)"),
}
#: The keys of a problem file that are options of :class:`SWMMEnv`: ``key -> (type, what it holds)``.
ENV_KEYS = {
    "overridden": (str, "what to do with a link SWMM switches itself: 'hold' or 'refuse' (default: hold pumps, "
                        "refuse links set by rules)"),
    "threads": (int, "SWMM's THREADS for the runs (default 1)"),
    "control_step": (float, "with a [policy]: seconds between its control steps (default: the policy's, else 900)"),
    "timeout": (float, "the most seconds one simulation may take (default: no limit)"),
    "continuity_threshold": (float, "the flow-routing continuity error (percent) above which a run is flagged "
                                    "(default 10)"),
    "units": (str, "'US' or 'SI': the system the summaries show (default: the model's own)"),
}
_SCALARS = {str: "a string", float: "a number", int: "an integer", bool: "true or false"}


class ProblemError(ValueError):
    r"""A problem file that cannot be used, raised before any simulation.

    Attributes:
        path: The problem file.
        table: The table at fault (``"objective[2]"``, ``"fixed"``), or None for a
            top-level key or the whole file.
        key: The key at fault, or None.
    """

    def __init__(self, path: str | os.PathLike, message: str, table: str | None = None, key: str | None = None):
        where = ", ".join(p for p in (table, None if key is None else f"key {key!r}") if p)
        super().__init__(f"{path}: {where + ': ' if where else ''}{message}")
        self.path, self.table, self.key = str(path), table, key


def keys_markdown() -> str:
    r"""The table of every key a problem file takes (top level, ``[storm]``, its ``design``), as
    Markdown: what ``docs/problem-files.md`` shows (a test holds the two equal), so that the
    docs and the parser cannot drift."""
    from stormbo.scenarios.problem_rain import DESIGN_KEYS, STORM_KEYS

    rows = ["| key | required | what |", "|---|---|---|"]
    rows += [f"| `{k}` | {'yes' if required else 'no'} | {what} |" for k, (required, what) in KEYS.items()]
    rows += [f"| `{k}` | no | {what} |" for k, (_, what) in ENV_KEYS.items()]
    rows += [f"| `[storm]` `{k}` | no | {what} |" for k, what in STORM_KEYS.items()]
    rows += [f"| `design` `{k}` | {'yes' if k == 'depth' else 'no'} | argument of "
             f"`stormbo.storms.hyetographs.scs_hyetograph` |" for k in DESIGN_KEYS]
    return "\n".join(rows) + "\n"


def problem_terms() -> dict[str, type[Term]]:
    r"""The terms a problem file can name: ``{name: class}``.

    Every public :class:`~stormbo.objectives.Term` of :mod:`stormbo.objectives`
    whose arguments are numbers, strings or booleans (a new term there is available here
    as soon as its ``__init__`` is annotated so); :class:`Exp` and :class:`PerInflow`, which
    wrap other terms, are built in Python.
    """
    terms = {}
    for name, obj in vars(objectives).items():
        if (isinstance(obj, type) and issubclass(obj, Term) and obj is not Term and not name.startswith("_")
                and obj.__module__.startswith(objectives.__name__ + ".")
                and all(t in _SCALARS for t in _arguments(obj).values())):
            terms[name] = obj
    return dict(sorted(terms.items()))


def load_problem(path: str | os.PathLike, **options: Any) -> SWMMEnv:
    r"""The env a problem file describes (see the module's docstring for the format).

    Example:
        >>> env = load_problem("examples/alpha.toml")
        >>> env.summary()            # the uncontrolled network

    Args:
        path: The TOML problem file.
        **options: Keyword arguments of :class:`SWMMEnv` (e.g. ``max_workers``); ``name``
            overrides the file's.

    Returns:
        The :class:`SWMMEnv`, ``d = len(controls)`` (with a ``[policy]`` table: the
        policy's ``n_params``).

    Raises:
        ProblemError: unreadable TOML, a missing or unknown key, a value of the wrong type,
            an unknown term, a missing ``.inp``, or a link, node or pollutant the ``.inp``
            does not declare; naming the file, the table and the key.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ProblemError(path, "no such problem file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(path, f"not valid TOML: {exc}") from None
    for key in data:
        if key not in KEYS and key not in ENV_KEYS:
            raise ProblemError(path, f"unknown key; a problem file has {', '.join([*KEYS, *ENV_KEYS])}", key=key)
    for key, (required, what) in KEYS.items():
        if required and key not in data:
            raise ProblemError(path, f"missing: {what}", key=key)

    inp = _inp(path, data["inp"])
    env_options = _env_options(path, data)
    network = read_network(resolve_inp(inp))
    where = Path(resolve_inp(inp)).name
    controls = _controls(path, data["controls"], network, where)
    fixed = _fixed(path, data.get("fixed", {}), network, where, controls)
    tables = data["objective"]
    if not isinstance(tables, list) or not tables or not all(isinstance(t, dict) for t in tables):
        raise ProblemError(path, "expected one or more [[objective]] tables", key="objective")
    objective = sum(_term(path, f"objective[{k}]", table, network, where) for k, table in enumerate(tables, 1))
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise ProblemError(path, f"expected a string, got {name!r}", key="name")
    run_inp, ensemble, keep = rain_and_dates(resolve_inp(inp), data.get("storm"), data.get("start"),
                                             data.get("end"), path.parent, lambda m, t, k: ProblemError(path, m, t, k))
    changed = run_inp != resolve_inp(inp)
    run_inp = run_inp if changed else inp
    options = {"name": name, **env_options, **options}
    try:
        if ensemble:
            if "policy" in data:
                raise ProblemError(path, "a [policy] under a storm ensemble is built in Python "
                                         "(StormEnsembleEnv); here, give one storm", key="policy")
            options.pop("control_step", None)
            from stormbo.envs.storm_env import StormEnsembleEnv

            env = StormEnsembleEnv(run_inp, controls, objective, **ensemble, fixed=fixed or None, **options)
        elif "policy" in data:
            policy = _policy(path, data["policy"], inp, controls)
            env = SWMMEnv(run_inp, objective, policy=policy, fixed=fixed or None, **options)
        else:
            options.pop("control_step", None)
            env = SWMMEnv(run_inp, controls, objective, fixed=fixed or None, **options)
    except ValueError as exc:
        if isinstance(exc, ProblemError):
            raise
        key = next((k for k in ENV_KEYS if k in str(exc) and k in data), None)
        raise ProblemError(path, str(exc), key=key) from None
    keep(env)
    if changed:
        env.inp = inp  # the user's file; the runs read the copy with the storm and dates (env.run_inp)
    return env


def _env_options(path: Path, data: dict) -> dict[str, Any]:
    """The problem file's options of :class:`SWMMEnv`, their types checked (their values by the env)."""
    options = {}
    for key, (kind, _) in ENV_KEYS.items():
        if key in data:
            value = data[key]
            if not _is(value, kind):
                raise ProblemError(path, f"expected {_SCALARS[kind]}, got {value!r}", key=key)
            options[key] = kind(value)
    return options


# --- the parts --------------------------------------------------------------------------

def _inp(path: Path, inp: Any) -> str:
    if not isinstance(inp, str) or not inp:
        raise ProblemError(path, f"expected a path (string), got {inp!r}", key="inp")
    if inp.startswith("pystorms:"):
        try:
            found = Path(resolve_inp(inp))
        except SimulationError as exc:
            raise ProblemError(path, str(exc), key="inp") from None
    else:
        found = (path.parent / Path(inp).expanduser()).resolve()
        inp = str(found)
    if not found.is_file():
        raise ProblemError(path, f"SWMM input file not found: {found}", key="inp")
    return inp


def _controls(path: Path, controls: Any, network: Network, where: str) -> list[str]:
    if not isinstance(controls, list) or not controls or not all(isinstance(c, str) for c in controls):
        raise ProblemError(path, f"expected a non-empty list of link ids (strings), got {controls!r}", key="controls")
    if len(set(controls)) != len(controls):
        raise ProblemError(path, f"repeated links: {controls}", key="controls")
    for link in controls:
        try:
            check_settable(network, link, where)
        except ValueError as exc:
            raise ProblemError(path, str(exc), key="controls") from None
    return controls


def _fixed(path: Path, fixed: Any, network: Network, where: str, controls: list[str]) -> dict[str, float]:
    if not isinstance(fixed, dict):
        raise ProblemError(path, f"expected a table {{link id = setting}}, got {fixed!r}", key="fixed")
    for link, setting in fixed.items():
        try:
            check_settable(network, link, where)
        except ValueError as exc:
            raise ProblemError(path, str(exc), table="fixed", key=link) from None
        if link in controls:
            raise ProblemError(path, "the link is also in controls", table="fixed", key=link)
        if not _is(setting, float) or not math.isfinite(setting) or setting < 0.0:
            raise ProblemError(path, f"expected a finite setting >= 0, got {setting!r}", table="fixed", key=link)
    return {link: float(setting) for link, setting in fixed.items()}


def _policy(path: Path, spec: Any, inp: str, controls: list[str]):
    from stormbo.control.registry import POLICIES, make_policy  # lazy: stormbo.control imports stormbo.envs

    if not isinstance(spec, dict):
        raise ProblemError(path, f"expected a [policy] table, got {spec!r}", key="policy")
    if "name" not in spec:
        raise ProblemError(path, f"missing: the policy's name, one of {', '.join(POLICIES)}", "policy", "name")
    name = spec["name"]
    if name not in POLICIES:
        raise ProblemError(path, f"unknown policy {name!r}; one of {', '.join(POLICIES)}", "policy", "name")
    options = {k: tuple(v) if isinstance(v, list) else v for k, v in spec.items() if k != "name"}
    try:
        return make_policy(name, inp, controls, **options)
    except (TypeError, ValueError) as exc:
        unknown = re.search(r"unknown option '([^']*)'", str(exc))
        raise ProblemError(path, str(exc), "policy", unknown.group(1) if unknown else None) from None


def _term(path: Path, table: str, spec: dict, network: Network, where: str) -> Term:
    terms = problem_terms()
    if "term" not in spec:
        raise ProblemError(path, f"missing: the term's name, one of {', '.join(terms)}", table, "term")
    name = spec["term"]
    if name not in terms:
        raise ProblemError(path, f"unknown term {name!r}; one of {', '.join(terms)} (Exp and PerInflow wrap "
                           "other terms: build those in Python)", table, "term")
    cls = terms[name]
    arguments = _arguments(cls)
    kwargs = {k: v for k, v in spec.items() if k != "term"}
    for key, value in kwargs.items():
        if key not in arguments:
            raise ProblemError(path, f"unknown argument of {name}; it takes {', '.join(arguments)}", table, key)
        if not _is(value, arguments[key]):
            raise ProblemError(path, f"expected {_SCALARS[arguments[key]]}, got {value!r}", table, key)
        if arguments[key] is float and math.isnan(value):
            raise ProblemError(path, f"expected a number, got {value!r}", table, key)
    for key, parameter in inspect.signature(cls).parameters.items():
        if parameter.default is inspect.Parameter.empty and key not in kwargs:
            raise ProblemError(path, f"missing: {name} needs {_SCALARS[arguments[key]]} here", table, key)
    ids = {"link": network.links, "node": network.nodes, "pollutant": network.pollutants}
    for key, known in ids.items():
        if key in kwargs and kwargs[key] not in known:
            raise ProblemError(path, f"unknown {key} {kwargs[key]!r}: not in {where}"
                                     f"{did_you_mean(kwargs[key], known, key)}", table, key)
    try:
        term = cls(**kwargs)
        for reading in term.readings + term.final_readings:
            check_reading(network, reading, where)
    except (TypeError, ValueError) as exc:
        named = re.match(rf"{name}: (\w+) must", str(exc))  # a term's own check names its argument
        raise ProblemError(path, str(exc), table, named[1] if named and named[1] in kwargs else None) from None
    return term


def _arguments(cls: type) -> dict[str, Any]:
    """``{argument: annotated type}`` of a term's ``__init__`` (``float | None``, a number that
    may be left out, is ``float``)."""
    hints = typing.get_type_hints(cls.__init__)
    out = {}
    for k in inspect.signature(cls).parameters:
        kinds = [t for t in typing.get_args(hints.get(k)) if t is not type(None)]
        out[k] = kinds[0] if len(kinds) == 1 else hints.get(k)
    return out


def _is(value: Any, kind: Any) -> bool:
    if kind is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, kind)
