r"""A decision written into a plain ``.inp`` that SWMM alone runs as stormbo does.

:func:`export_inp` copies a network and adds ``[CONTROLS]`` rules (every line it adds or
changes ends in ``; written by stormbo``): SWMM's GUI, ``runswmm``, pyswmm or
``swmm.toolkit.solver`` then run the decision to the results of stormbo's run of it
(:func:`stormbo.engine.run.run`). Pure text. How close EPA-SWMM 5.2.4 comes (measured by
``tests/engine/test_export.py``):

- Settings held: ``IF SIMULATION TIME >= 0 THEN ORIFICE O1 SETTING = 0.3``, applied inside
  the first step before it is routed, as stormbo's setting before it: bit-identical. A link
  SWMM changes itself (a rule of the file, a pump's start-up/shut-off depths) is set at the
  first step only (``SIMULATION TIME < 0.0000004`` h: the rules read 1 ms then, 2 ms or more
  after) or, with ``reapply``, at every step, the pump's switch as a rule (``IF NODE J DEPTH
  < shut-off THEN PUMP P SETTING = 0``): bit-identical. The file's rules are kept and win.
- ``Schedule``: a rule per window and link, from the step after which stormbo's clock (whole
  seconds, rounded, clipped at 23:59:59) reaches the window's first control step, found by
  redoing the engine's date arithmetic: bit-identical (a window starting between control
  steps starts at the next, unless a routing step crossing the previous one ends past it).
- ``DepthRule``: rules keep no memory, and ``RULE_STEP`` cuts the routing steps (0.1-3 % on
  theta's objective). A rule acts at the first step of each control period (the sign of
  ``STORMBO_PHASE``) unless the link's setting marks the period acted: odd periods write the
  settings one ulp away. Per-step flows within 2e-13 relative (a step ending exactly 0.501 s
  before a control step may act a step apart); a setting 0 becomes 5e-324, which SWMM counts
  as open: up to 2e-3 on theta's objective (1 decision in 20).
"""

from __future__ import annotations

import datetime as dt
import math
import os
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping, Sequence

from stormbo.engine.inp import Network, read_network, resolve_inp, sections, tokens

__all__ = ["export_inp"]

_TAG = "; written by stormbo"
_FIRST = "SIMULATION TIME < 0.0000004"  # decimal hours: true at the first routing step only
_KEYWORD = {"orifice": "ORIFICE", "weir": "WEIR", "pump": "PUMP", "outlet": "OUTLET"}
_POLICIES = {("stormbo.control.schedule", "Schedule"): "Schedule",
             ("stormbo.control.depth_rule", "DepthRule"): "DepthRule", ("stormbo.engine.policy", "Static"): "Static"}


def export_inp(inp: str | os.PathLike, out: str | os.PathLike, settings: Mapping[str, float] = (), *,
               policy: Any = None, params: Sequence[float] | None = None, control_step: float = 900.0,
               reapply: bool = False, network: Network | None = None) -> Path:
    r"""Write a copy of ``inp`` that SWMM alone runs to the results of stormbo's run of the decision
    (the arguments of a :class:`~stormbo.engine.run.Task`).

    Args:
        inp: The network (or ``"pystorms:NAME"``); read, never written.
        out: Where to write the copy (not ``inp`` itself).
        settings: ``{link id: setting}`` held from the first routing step.
        policy: None, a ``Static``, a ``Schedule`` or a ``DepthRule`` setting its links.
        params: The policy's decision (``n_params`` values in [0, 1]).
        control_step: Seconds between the policy's control steps.
        reapply: The settings set again before every routing step (``Task.reapply``).
        network: ``read_network(inp)``, if already read.

    Returns:
        The path written.

    Raises:
        TypeError: a policy SWMM's rules cannot express (settings, Schedule, DepthRule can).
        ValueError: ``out`` is ``inp``; an unknown or conduit link; bad params; a case the
            rules cannot reproduce (the message says which).
    """
    source, out = Path(resolve_inp(os.fspath(inp))), Path(out)
    if out.resolve() == source.resolve():
        raise ValueError(f"export_inp writes a copy: out {out} is the network itself")
    lines = source.read_text().splitlines()
    net = network if network is not None else read_network(source)
    held = {str(k): float(v) for k, v in dict(settings).items()}
    kind = None if policy is None else _POLICIES.get((type(policy).__module__, type(policy).__qualname__))
    if policy is not None and kind is None:
        raise TypeError(f"SWMM's [CONTROLS] rules cannot express policy {getattr(policy, 'name', type(policy).__name__)}"
                        ": only settings held, a Schedule or a DepthRule can be exported")
    acting = tuple(policy.controls) if kind else ()
    if kind:
        params = [float(p) for p in (params if params is not None else ())]
        if len(params) != policy.n_params or not all(0.0 <= p <= 1.0 for p in params):
            raise ValueError(f"{kind} takes {policy.n_params} params in [0, 1], got {params}")
        held = {k: v for k, v in held.items() if k not in acting}
    opts = {w[0].upper(): w[1] for w in (tokens(lines[i]) for i in sections(lines).get("OPTIONS", [])) if len(w) > 1}
    rule_step = _seconds(opts.get("RULE_STEP", "0"))
    if kind in ("Schedule", "DepthRule") and rule_step > 0:
        raise ValueError(f"RULE_STEP {opts['RULE_STEP']} in {source.name}: a policy's rules must be evaluated at every "
                         f"routing step (set RULE_STEP to 0 in the network)")
    for link in [*held, *acting]:
        if net.links.get(link) not in _KEYWORD:
            raise ValueError(f"link {link!r} is {net.links.get(link, 'not in the network')}: "
                             f"only orifices, weirs, pumps and outlets take a setting")
        touched = net.overrides(link)
        if touched and (link in acting and (kind == "DepthRule" or not reapply) or reapply and rule_step > 0):
            raise ValueError(f"link {link!r} is also set by {' and '.join(touched)}: SWMM's rules reproduce stormbo's run "
                             f"there for settings held, or a policy other than DepthRule with reapply=True, and with "
                             f"reapply under RULE_STEP 0 only")
    if kind == "Static":  # its links SWMM changes itself are refused above unless reapply
        held.update(zip(acting, params))
    rules = [r for link, v in held.items() for r in _held(net, link, v, reapply, f"{link} held at {v!r}")]
    if kind == "Schedule":
        rules += _schedule(net, policy, params, control_step, opts)
    elif kind == "DepthRule":
        rules += _depth_rule(net, policy, params, control_step, opts, lines)
    out.write_text("\n".join(_insert(lines, rules, [c for c in [*held, *acting] if net.links[c] == "orifice"])) + "\n")
    return out


def _rule(name: str, why: str, premises: Sequence[str], action: str) -> list[str]:
    """One rule, every line commented."""
    lines = [f"RULE {name}", *(("IF " if i == 0 else "AND ") + p for i, p in enumerate(premises)), f"THEN {action}"]
    return [f"{lines[0]:<40} {_TAG}: {why}"] + [f"{line:<40} {_TAG}" for line in lines[1:]]


def _held(net: Network, link: str, value: float, reapply: bool, why: str, when: Sequence[str] = (),
          name: str | None = None) -> list[str]:
    """Rules setting ``link`` to ``value`` while ``when`` holds, as stormbo's setting before each step."""
    name, act = name or f"STORMBO_{link}", f"{_KEYWORD[net.links[link]]} {link} SETTING"
    if net.overrides(link) and not reapply:  # set once, then SWMM's own switching or rules, as in stormbo's run
        return _rule(name, why + " from the first routing step", [_FIRST], f"{act} = {value!r}")
    out, (on, off) = [], net.pump_switches.get(link, (0.0, 0.0))
    for depth, rel, to, what in ((off, "<", 0, "OFF"), (on, ">", 1, "ON")):  # SWMM's switch, within the step
        if depth > 0 and (value > 0) == (to == 0):
            out = _rule(f"{name}_{what}", f"{why}: {'off below its shut-off' if to == 0 else 'on above its start-up'} "
                        f"depth {depth!r}, as SWMM switches it within each step",
                        [*when, f"NODE {net.link_nodes[link][0]} DEPTH {rel} {depth!r}"], f"{act} = {to}")
    return out + _rule(name, why, list(when) or ["SIMULATION TIME >= 0"], f"{act} = {value!r}")


def _schedule(net: Network, policy: Any, params: list[float], step: float, opts: dict) -> list[str]:
    start, duration = _start(opts)
    k, n = policy.windows, len(policy.controls)
    # window w begins at the first control step at or after w D / k (Schedule.window of stormbo's clock)
    firsts = [math.ceil(math.ceil(Fraction(w * duration, k) / Fraction(step)) * Fraction(step)) for w in range(k)]
    hours = [repr(_threshold(start, s) / 3600.0) for s in firsts]
    out = []
    for w in range(k):
        when = [f"SIMULATION TIME {rel} {hours[j]}" for rel, j in ((">=", w), ("<", w + 1)) if 0 < j < k]
        for i, link in enumerate(policy.controls):
            v = params[w * n + i]
            out += _held(net, link, v, True, f"{link} = {v!r} in window {w} of {k}", when, f"STORMBO_{link}_W{w}")
    return out


def _depth_rule(net: Network, policy: Any, params: list[float], step: float, opts: dict, lines: list[str]) -> list[str]:
    if step != int(step) or _seconds(opts.get("ROUTING_STEP", "20"), hours=False) >= step:
        raise ValueError(f"a DepthRule exports with a control step of whole seconds longer than ROUTING_STEP, got {step}")
    start, duration = _start(opts)
    midnight = (86400 - _decode(start)[1]) % 86400 or 86400  # seconds from the start to the next midnight
    phase = "86400*STORMBO_T+0.5005"  # a period begins 0.5 s early (stormbo's clock rounds) ...
    if any((midnight + 86400 * j) % step == 0 for j in range(int(duration // 86400) + 1)):  # ... 1 ms at midnight
        phase += (f"-0.5*STEP(-{math.cos(2 * math.pi * 0.5 / 86400.0)!r}"  # SWMM reads ")-x" as ") (-x)"
                  f"+COS(6.283185307179586*(STORMBO_T-{(midnight - 0.2) / 86400.0!r})))")
    out = [f"VARIABLE STORMBO_T = SIMULATION TIME {_TAG}: days since the start",
           f"EXPRESSION STORMBO_PHASE = SIN(3.141592653589793*({phase})/{int(step)}) "
           f"{_TAG}: > 0 in even control periods of {int(step)} s, < 0 in odd ones"]
    for i, (link, node) in enumerate(zip(policy.controls, policy.sensors)):
        a, b, h = params[3 * i: 3 * i + 3]
        depth = h * _full_depth(net, node, lines)
        act, why = f"{_KEYWORD[net.links[link]]} {link} SETTING", f"{link} = {a!r} if {node} < {depth!r} else {b!r}"
        if a == b:
            out += _held(net, link, a, True, why)
            continue
        a1 = _other(a, {a, b})
        b1 = _other(b, {a, b, a1})
        for period, first, (x, y), marks in (("0", _FIRST, (a, b), ()), ("E", "STORMBO_PHASE > 0", (a, b), (a, b)),
                                             ("O", "STORMBO_PHASE < 0", (a1, b1), (a1, b1))):
            for tag, rel, value in (("A", "<", x), ("B", ">=", y)):
                out += _rule(f"STORMBO_{link}_{period}{tag}", f"{why}, " + ("once a control period" if marks else "at t = 0"),
                             [first, *(f"{act} <> {m!r}" for m in marks), f"NODE {node} DEPTH {rel} {depth!r}"],
                             f"{act} = {value!r}")
    return out


def _other(value: float, taken: set) -> float:
    """A setting one ulp from ``value``, in [0, 1] and not in ``taken`` (an odd period's mark)."""
    return next(c for c in (math.nextafter(value, 2.0), math.nextafter(value, -1.0)) if 0.0 <= c <= 1.0 and c not in taken)


def _full_depth(net: Network, node: str, lines: list[str]) -> float:
    """SWMM's full depth of a sensor as ``RunInfo.full_depth`` reads it, where no link raises it to its crown."""
    kind, found = net.nodes.get(node), sections(lines)
    row = next((w for w in map(tokens, (lines[i] for i in found.get("STORAGE" if kind == "storage" else "JUNCTIONS", [])))
                if w[:1] == [node]), None)
    bottom = {w[0] for w in (tokens(lines[i]) for i in found.get("ORIFICES", [])) if len(w) > 3 and w[3].upper() == "BOTTOM"}
    raising = [link for link, (n1, n2) in net.link_nodes.items() if (n1 == node and net.links[link] != "pump"
               and link not in bottom) or (n2 == node and net.links[link] == "conduit")]
    at = 6 if row is not None and len(row) > 4 and row[4].upper() == "TABULAR" else 8  # a storage's surcharge depth
    if row is None or raising and (kind == "junction" or len(row) > at and float(row[at]) > 0):
        raise ValueError(f"DepthRule sensor {node!r}: only a storage, or a junction no link raises to its crown, has "
                         f"a full depth readable from the text")
    ucf = 1.0 if net.length_units == "ft" else 0.3048  # SWMM holds ft: the text's value through its units
    return float(row[2]) / ucf * ucf


def _seconds(text: str, hours: bool = True) -> float:
    """A time of ``[OPTIONS]`` in seconds: ``H:MM[:SS]``, or decimal hours (seconds if not ``hours``)."""
    if ":" in text:
        return float(sum(int(p) * f for p, f in zip(text.split(":"), (3600, 60, 1))))
    return float(text) * (3600.0 if hours else 1.0)


def _start(opts: dict) -> tuple[float, int]:
    """SWMM's start (its ``DateTime``, days since 1899-12-30) and the duration in whole seconds."""
    stamps = []
    for key in ("START", "END"):
        date = opts.get(f"{key}_DATE", opts.get("START_DATE", "1/1/2004")).split("/")
        if len(date) != 3:
            raise ValueError(f"unreadable {key}_DATE {'/'.join(date)!r} (expected MM/DD/YYYY)")
        days = (dt.date(int(date[2]), int(date[0]), int(date[1])) - dt.date(1899, 12, 30)).days
        text = opts.get(f"{key}_TIME", "0:00:00")
        stamps.append(days + (_seconds(text) / 86400.0 if ":" in text else float(text) / 24.0))
    (d0, s0), (d1, s1) = _decode(stamps[0]), _decode(stamps[1])
    return stamps[0], (d1 - d0) * 86400 + s1 - s0


def _decode(t: float) -> tuple[int, int]:
    """SWMM's ``datetime_decodeTime``: the day and its second, rounded (clipped at 86399)."""
    day = math.floor(t)
    return day, min(math.floor((t - day) * 86400.0 + 0.5), 86399)


def _threshold(start: float, second: int) -> float:
    """The time (s) at which SWMM's rules must switch to act at the step after which stormbo's
    clock first reads ``second`` (``closed_loop.Control``): the engine's date arithmetic, redone."""
    day, secs = _decode(start)

    def clock(ms: int) -> int:  # after a step ending ms after the start (getDateTime adds 1 ms)
        d, s = _decode(day + (secs + (ms + 1) / 1000.0) / 86400.0)
        return (d - day) * 86400 + s - secs

    lo, hi = 1000 * second - 1000, 1000 * second  # clock(lo) < second <= clock(hi)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if clock(mid) >= second else (mid, hi)
    return (hi + 0.5) / 1000.0  # the rules read a step's start plus 1 ms: halfway between hi's and lo's


def _insert(lines: list[str], rules: list[str], orifices: list[str]) -> list[str]:
    """``lines`` with ``rules`` after the rules of ``[CONTROLS]`` (added if missing), and the controlled
    orifices' CloseTime 0 (stormbo's settings take effect at once)."""
    lines, found = list(lines), sections(lines)
    for i in found.get("ORIFICES", []):
        words = tokens(lines[i])
        if words and words[0] in orifices and len(words) > 7 and float(words[7]) > 0:
            lines[i] = "  ".join(words[:7] + ["0"] + words[8:]) + f" {_TAG}: CloseTime 0, as stormbo's settings"
    low = min((float(w[1]) for w in (tokens(lines[i]) for i in found.get("CONTROLS", []))
               if len(w) > 1 and w[0].upper() == "PRIORITY"), default=0.0)
    if low < 0:  # at the file's lowest priority, listed after its rules: theirs win
        rules = [x for line in rules for x in ([line, f"{f'PRIORITY {low!r}':<40} {_TAG}"] if line[:4] == "THEN" else [line])]
    if "CONTROLS" not in found:
        return lines + [f";; {_TAG[2:]}: the section of the rules below", "[CONTROLS]"] + rules
    at = max(found["CONTROLS"], default=next(i for i, x in enumerate(lines) if x.strip().upper() == "[CONTROLS]"))
    while not lines[at].strip() and at - 1 in found["CONTROLS"]:
        at -= 1
    return lines[: at + 1] + rules + lines[at + 1:]
