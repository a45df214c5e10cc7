r"""The policies by name (``POLICIES``), for a network and its controlled links, and
:func:`with_policy`: a static env (a scenario, a problem file) turned into the same
problem under a policy.

    >>> from stormbo.scenarios import Epsilon
    >>> env = with_policy(Epsilon(), "constant-flow")    # epsilon's objective, 11 heads to tune
    >>> env.policy
    ConstantFlow(controls=['ISD001', ..., 'ISD011'], heads=(0.5, 5), min_setting=0.09, control_step=300)
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

from stormbo.control.constant_flow import EPSILON_DAMS, ConstantFlow
from stormbo.control.depth_rule import DepthRule
from stormbo.control.equal_filling import EPSILON_FEEDBACK, EqualFilling
from stormbo.control.schedule import Schedule
from stormbo.engine.policy import Policy, Static

if TYPE_CHECKING:  # pragma: no cover
    from stormbo.envs.swmm import SWMMEnv

__all__ = ["POLICIES", "make_policy", "with_policy", "describe_policies"]

#: ``factory(inp, controls, **options) -> Policy``.
PolicyFactory = Callable[..., Policy]


def _upstream(inp: str, controls: Sequence[str]) -> list[str]:
    from stormbo.engine.inp import read_network, resolve_inp

    network = read_network(resolve_inp(inp))
    missing = [c for c in controls if c not in network.link_nodes]
    if missing:
        raise ValueError(f"{inp}: no link {missing[0]!r}")
    return [network.link_nodes[c][0] for c in controls]


def _is_epsilon(inp: str, controls: Sequence[str]) -> bool:
    from stormbo.engine.inp import resolve_inp

    try:
        same = Path(resolve_inp(inp)).resolve() == Path(resolve_inp("pystorms:epsilon")).resolve()
    except Exception:  # pystorms missing: not its network
        return False
    return same and tuple(controls) == EPSILON_DAMS


def _static(inp: str, controls: Sequence[str], **options: Any) -> Policy:
    return Static(controls, **options)


def _schedule(inp: str, controls: Sequence[str], **options: Any) -> Policy:
    return Schedule(controls, **options)


def _depth_rule(inp: str, controls: Sequence[str], **options: Any) -> Policy:
    sensors = options.pop("sensors", None) or _upstream(inp, controls)
    return DepthRule(controls, sensors, **options)


def _constant_flow(inp: str, controls: Sequence[str], **options: Any) -> Policy:
    return ConstantFlow(inp, controls, **options)


def _equal_filling(inp: str, controls: Sequence[str], **options: Any) -> Policy:
    if "feedback" not in options and _is_epsilon(inp, controls):
        options["feedback"] = EPSILON_FEEDBACK
    return EqualFilling(inp, controls, **options)


#: name -> ``factory(inp, controls, **options)``; the names of ``--policy`` and of a problem
#: file's ``[policy]`` table. ``options`` are the policy's keyword arguments (e.g. ``windows``
#: for ``schedule``, ``heads`` for ``constant-flow``). ``depth-rule`` reads at the node upstream
#: of each link unless ``sensors`` are given; ``equal-filling`` on pystorms' epsilon with its
#: 11 dams has the authors' TSS feedback unless ``feedback`` is given.
POLICIES: dict[str, PolicyFactory] = {
    "static": _static,
    "schedule": _schedule,
    "depth-rule": _depth_rule,
    "constant-flow": _constant_flow,
    "equal-filling": _equal_filling,
}

#: The class each built-in name makes (for its options).
_CLASSES = {"static": Static, "schedule": Schedule, "depth-rule": DepthRule, "constant-flow": ConstantFlow,
            "equal-filling": EqualFilling}

#: One line per policy, for ``stormbo scenarios``.
DESCRIPTIONS = {
    "static": "one setting per link, held for the whole run (the paper's strategy); 1 parameter a link",
    "schedule": "piecewise-constant settings over `windows` equal time windows; windows x links parameters",
    "depth-rule": "per link, opening a below a tuned depth at its upstream node, b above; 3 parameters a link",
    "constant-flow": "the pystorms authors' rule: each weir holds a tuned head over its crest, every 5 min; "
                     "1 parameter a weir",
    "equal-filling": "the pystorms authors' rule: constant-flow openings drawn to their mean (epsilon: outlet "
                     "dams follow the TSS), every 5 min; 1 a weir + 1 (+1 with feedback)",
}


def make_policy(name: str, inp: str, controls: Sequence[str], **options: Any) -> Policy:
    r"""A policy by its registry name, for a network and its controlled links.

    Args:
        name: A key of :data:`POLICIES`.
        inp: The ``.inp`` (or ``"pystorms:NAME"``), which some policies read (the weirs'
            geometry, the nodes upstream of the links).
        controls: The links the policy sets.
        **options: The policy's keyword arguments.

    Returns:
        The policy.

    Raises:
        ValueError: An unknown name, or options the policy refuses.
    """
    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; one of {', '.join(POLICIES)}")
    cls = _CLASSES.get(name)
    if cls is not None:
        known = [k for k in inspect.signature(cls).parameters if k not in ("inp", "controls")]
        for key in options:
            if key not in known:
                raise ValueError(f"policy {name}: unknown option {key!r}; it takes {', '.join(known) or 'none'}")
    return POLICIES[name](str(inp), list(controls), **options)


def with_policy(env: SWMMEnv, policy: str | Policy, **options: Any) -> SWMMEnv:
    r"""The same problem as a static env (its network, objective, fixed links, recordings and
    name) with its controlled links set by a policy instead.

    Args:
        env: A static env (a scenario or a problem file's env).
        policy: A :class:`Policy`, or a name of :data:`POLICIES` built for ``env.controls``.
        **options: The policy's keyword arguments (with a name), plus ``control_step``, ``executor``,
            ``max_workers``, ``timeout`` and ``units`` of the new env (by default the env's own,
            as its ``overridden`` and ``continuity_threshold``).

    Returns:
        A new :class:`~stormbo.envs.SWMMEnv`; ``env`` is left as it was.
    """
    from stormbo.envs.swmm import SWMMEnv

    special = [m for m in ("evaluate", "simulate", "uncontrolled", "_task")
               if getattr(type(env), m, None) is not getattr(SWMMEnv, m)]
    if special:  # e.g. a storm ensemble: its runs are not the network's plain runs
        raise ValueError(f"{type(env).__name__} runs its own way ({', '.join(special)}); build it with policy=... "
                         "instead of with_policy")
    env_options = {k: options.pop(k) for k in ("control_step", "max_workers", "timeout", "units", "executor")
                   if k in options}
    if isinstance(policy, str):
        policy = make_policy(policy, env.inp, env.controls, **options)
    elif options:
        raise ValueError(f"policy options {sorted(options)} apply to a policy given by name only")
    for key in ("max_workers", "timeout", "units", "overridden", "continuity_threshold"):
        env_options.setdefault(key, getattr(env, key))
    # a scenario's private copy (delta's edited file) lives as long as its env: keep both
    new = SWMMEnv(env.run_inp, env.objective, policy=policy, fixed=env.fixed or None, record=env.record,
                  name=env.name, **env_options)
    new.inp, new.source = env.inp, env
    return new


def describe_policies() -> str:
    """The policies, one line each (``stormbo scenarios``)."""
    return "\n".join(f"  {name}: {DESCRIPTIONS.get(name, '')}" for name in POLICIES)
