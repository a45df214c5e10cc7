"""The commands on one decision: ``simulate`` (its summary against the uncontrolled network),
``check`` (controls that change nothing), ``export`` (the decision written into an ``.inp``)."""

from __future__ import annotations

import argparse

import numpy as np


def simulate_command(args: argparse.Namespace) -> int:
    """``stormbo simulate``: one decision's hydrologic summary against the uncontrolled
    network's (``stormbo.envs.summary.summarize``), and optionally the Fig. 3-style plot."""
    from stormbo.envs.summary import summarize

    with _make_env(args.scenario, args.policy, units=args.units) as env:
        x = _read_decision(env, args)
        controlled, uncontrolled = env.simulate(x), env.simulate(None)
    ours, base = summarize(env, controlled), summarize(env, uncontrolled)
    print(f"{env.name}{_policy_name(env)}: {_decision(env, x, '{:g}')} vs uncontrolled "
          f"(values in {_system(ours)} units; the performance in {env.performance_unit})")
    labels = list(dict.fromkeys([*ours.index, *base.index]))  # a node may flood under one decision only
    width = max(44, *(len(label) + 2 for label in labels))
    print(f"  {'':<{width}}{'controlled':>14}{'uncontrolled':>14}{'change':>10}")
    for label in labels:
        a, b = (_value(s, label) for s in (ours, base))
        change = f"{100 * (a - b) / b:+.2f}%" if b and np.isfinite(a) and np.isfinite(b) else ""
        print(f"  {label:<{width}}{a:>14.6g}{b:>14.6g}{change:>10}")
    _flag(env, controlled, "controlled")
    plot = args.plot
    if plot:
        from stormbo.plotting import plot_response

        plot_response(env, controlled, uncontrolled).savefig(plot, dpi=120, bbox_inches="tight")
        print(f"  plot: {plot}")
    return 0


def check_command(args: argparse.Namespace) -> int:
    """``stormbo check``: each control at its two bounds (the others at 0.5); says which change
    nothing (``SWMMEnv.check_controls``)."""
    with _make_env(args.scenario, args.policy) as env:
        print(f"{env.name}{_policy_name(env)}: each control at 0 and at 1, the others at 0.5 "
              f"({2 * env.dim} simulations)")
        report_checks(env, env.check_controls())
    return 0


def report_checks(env, table, quiet: bool = False) -> list[str]:
    """Print what :meth:`SWMMEnv.check_controls` found (the whole table unless ``quiet``) and
    return the controls that change nothing."""
    unit = env.network.volume_unit
    if not quiet:
        print(f"  {'control':<14}{'performance at 0':>18}{'at 1':>14}{f'volume at 0 ({unit})':>22}{'at 1':>14}")
        for name, row in table.iterrows():
            print(f"  {name:<14}{row['performance at 0']:>18.6g}{row['performance at 1']:>14.6g}"
                  f"{row['volume at 0']:>22.6g}{row['volume at 1']:>14.6g}{'   changes nothing' if row['dead'] else ''}")
    dead = [str(n) for n in table.index[table["dead"]]]
    why = ("a weir or link SWMM overrides, a pump that never runs?" if env.held else
           "with the other parameters at 0.5; it may matter elsewhere")
    for name in dead:
        row = table.loc[name]
        print(f"  check: {name} changes nothing: performance {row['performance at 0']:.6g} at 0 and at 1, "
              f"the same flows and flooding ({why})")
    if not dead and not quiet:
        print("  every control changes the outcome")
    return dead


def export_command(args: argparse.Namespace) -> int:
    """``stormbo export``: a decision (given, or a run's recommendation) written into an ``.inp``
    that SWMM alone runs (``SWMMEnv.write_inp``)."""
    with _make_env(args.scenario, args.policy) as env:
        if args.run is not None:
            x = _from_run(env, args.run)
        else:
            x = _read_decision(env, args)
        path = env.write_inp(x, args.out)
    print(f"{env.name}{_policy_name(env)}: {_decision(env, x, '{:g}')}")
    print(f"  wrote {path}: SWMM alone (its GUI, runswmm, pyswmm) runs it to the performance stormbo computes")
    return 0


def _read_decision(env, args: argparse.Namespace) -> np.ndarray:
    """The decision ``--actions`` (settings held) or ``--params`` (a policy's, from ``--policy`` or
    the problem file's ``[policy]``) gives, checked against the env."""
    flag, other = ("--actions", "--params") if env.held else ("--params", "--actions")
    text, wrong = (args.actions, args.params) if env.held else (args.params, args.actions)
    if wrong is not None:
        raise ValueError(f"{other} does not apply to {env.name}{_policy_name(env)}: give {flag}"
                         + ("" if env.held else f" (the {env.dim} parameters of {env.policy.name})"))
    if text is None:
        raise ValueError(f"give {flag}" + (" (or --policy NAME --params ...)" if env.held else
                                           f" (the {env.dim} parameters of {env.policy.name})"))
    try:
        x = np.array([float(a) for a in text.split(",")])
    except ValueError:
        raise ValueError(f"{flag} must be comma-separated numbers, got {text!r}") from None
    env.check(x)
    return x


def _from_run(env, run: str) -> np.ndarray:
    """The recommended decision of a run directory of ``stormbo optimize`` (its ``result.json``)."""
    import json
    from pathlib import Path

    path = Path(run) / "result.json"
    if not path.is_file():
        raise FileNotFoundError(f"no result.json in {run}: give the --out directory of `stormbo optimize`")
    x = np.array(json.loads(path.read_text())["recommended_x"], dtype=np.float64)
    if x.shape != (env.dim,):
        raise ValueError(f"{path} holds a decision of {x.size} values; {env.name}{_policy_name(env)} takes {env.dim}"
                         " (was the run under another --policy?)")
    env.check(x)
    return x


def _value(summary, label: str) -> float:
    if label in summary.index:
        return float(summary[label])
    return 0.0 if label.startswith("flooding at ") else float("nan")  # no row: the node did not flood


def _system(summary) -> str:
    return summary.attrs.get("units", "")


def _flag(env, frame, what: str) -> None:
    """Say it when a decision floods nodes its objective does not charge."""
    outside = frame.attrs.get("flooding_outside") or {}
    if outside:
        unit = env.network.volume_unit
        nodes = ", ".join(f"{n} {v:.3g} {unit}" for n, v in list(outside.items())[:5])
        more = f" and {len(outside) - 5} more" if len(outside) > 5 else ""
        print(f"  flagged: flooding outside the objective ({what}): {nodes}{more}; "
              "add SystemFlooding(weight) to the objective to count it")


def _make_env(scenario: str, policy: str | None, **options):
    """The scenario's (or problem file's) env, under ``policy`` (a name of
    ``stormbo.control.POLICIES``) when given."""
    from stormbo.scenarios import make_env

    if policy is None:
        return make_env(scenario, **options)
    from stormbo.control import POLICIES, with_policy

    if policy not in POLICIES:  # before building anything
        raise ValueError(f"unknown policy {policy!r}; one of {', '.join(POLICIES)}")
    return with_policy(make_env(scenario, max_workers=0), policy, **options)


def _policy_name(env) -> str:
    return "" if getattr(env, "held", True) else f" under {env.policy.name}"


def _decision(env, x: np.ndarray, form: str = "{:.4f}") -> str:
    names = getattr(env, "decision_names", None) or [f"x_{j}" for j in range(len(x))]
    return ", ".join(f"{c}={form.format(v)}" for c, v in zip(names, x))
