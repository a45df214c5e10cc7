r"""The options of a registered optimizer, read from its class: what a command line offers.

An option is a keyword of the class's ``__init__`` (after ``objective, budget, seed``) whose
annotation is ``int``, ``float``, ``str`` or ``bool`` (``X | None`` included), with its default
and, as help, its entry in the class docstring's ``Args:`` section (Google style, the first
sentence; or of its ``__init__``'s docstring). Keywords the registry fixes (``ga-paper``'s ``preset``), the run's own (``out``,
``resume``, ``progress``, ``initial_X``) and those of other types (``model_options``, a dict;
``features``, an array) are not options. An optimizer added to :data:`~stormbo.optim.OPTIMIZERS`
as a :class:`~stormbo.optim.registry.LazyFactory` gets its options on the command line without
a line of :mod:`stormbo.cli`.

    >>> [o.flag for o in optimizer_options("tpe")]
    ['--n-startup']
"""

from __future__ import annotations

import argparse
import inspect
import re
import typing
from dataclasses import dataclass
from typing import Any

from stormbo.optim.registry import OPTIMIZERS, LazyFactory

__all__ = ["Option", "add_arguments", "docstring_args", "optimizer_options", "takers"]

#: Keywords of every optimizer that belong to the run, not to the optimizer.
RUN_KEYWORDS = ("out", "resume", "progress", "initial_X")
_TYPES = {"int": int, "float": float, "str": str, "bool": bool}


@dataclass(frozen=True)
class Option:
    r"""One option of an optimizer.

    Attributes:
        name: The keyword (e.g. ``"n_init"``).
        type: ``int``, ``float``, ``str`` or ``bool``.
        default: Its default in the signature (None: the optimizer chooses).
        help: Its ``Args:`` entry's first sentence (plain text).
    """

    name: str
    type: type
    default: Any
    help: str

    @property
    def flag(self) -> str:
        """The command line's spelling: ``--n-init`` for ``n_init``."""
        return "--" + self.name.replace("_", "-")


def optimizer_options(name: str) -> list[Option]:
    r"""The options of the optimizer registered as ``name`` (its module is imported).

    Args:
        name: A key of :data:`~stormbo.optim.OPTIMIZERS`.

    Returns:
        Its options in the order of its signature (none for a factory that is not a
        :class:`~stormbo.optim.registry.LazyFactory`: its class is unknown).
    """
    factory = OPTIMIZERS[name]
    if not isinstance(factory, LazyFactory):
        return []
    cls = factory.load()
    helps: dict[str, str] = {}
    for klass in reversed(cls.__mro__):  # a subclass's entry wins; the class's Args, or its __init__'s
        init = vars(klass).get("__init__")
        helps.update(docstring_args(klass.__doc__ or ""))
        helps.update(docstring_args(getattr(init, "__doc__", None) or ""))
    options = []
    for p in _parameters(cls):
        kind = _kind(p.annotation)
        if (p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL) or p.name in factory.fixed or p.name in RUN_KEYWORDS
                or kind is None):
            continue
        default = None if p.default is inspect.Parameter.empty else p.default
        options.append(Option(p.name, kind, default, helps.get(p.name, "")))
    return options


def _parameters(cls: type) -> list[inspect.Parameter]:
    """The keywords of ``cls.__init__`` after ``objective, budget, seed``, and those of the
    ``__init__`` its ``**kwargs`` go on to up the MRO (e.g. a peer's ``q``), each once."""
    seen, out = set(), []
    for klass in cls.__mro__:
        init = vars(klass).get("__init__")
        if init is None:
            continue
        parameters = list(inspect.signature(init).parameters.values())[4:]  # self, objective, budget, seed
        out += [p for p in parameters if p.name not in seen and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)]
        seen.update(p.name for p in parameters)
        if not any(p.kind == p.VAR_KEYWORD for p in parameters):
            break
    return out


def add_arguments(command: argparse.ArgumentParser, options: dict[str, list[Option]]) -> None:
    r"""The options of the optimizers as arguments of an ``argparse`` (sub)command.

    One argument per option (the union over the optimizers, each option's help naming those
    that take it when there are several), ``--[no-]NAME`` for a bool; an option not given on
    the command line is absent from the namespace, whose key of a given one is ``"option NAME"``.

    Args:
        command: The parser of the command (``stormbo optimize``, ``stormbo compare``).
        options: ``{optimizer name: its options}`` (:func:`optimizer_options`).
    """
    seen: dict[str, list[tuple[str, Option]]] = {}
    for name, found in options.items():
        for option in found:
            seen.setdefault(option.name, []).append((name, option))
    if not seen:
        return
    group = command.add_argument_group(f"options of {', '.join(options)} (the keywords of the optimizer's class)")
    for key, taking in seen.items():
        option = taking[0][1]
        text = option.help.replace("%", "%%")
        if option.default is not None and "default" not in text:
            text = text.removesuffix(".") + f" (default {option.default})."
        if len(options) > 1:
            text = f"{', '.join(n for n, _ in taking)}: {text}"
        if option.type is bool:
            group.add_argument(option.flag, action=argparse.BooleanOptionalAction, default=argparse.SUPPRESS,
                               dest=f"option {key}", help=text)
        else:
            group.add_argument(option.flag, type=option.type, default=argparse.SUPPRESS, dest=f"option {key}",
                               metavar=option.type.__name__.upper(), help=text)


def takers(flag: str) -> tuple[str, list[str]]:
    r"""The registered optimizers that take the command-line option ``flag`` (``--n-init``,
    ``--no-composite``), and how to show it (``--[no-]composite`` for a bool); every
    registered optimizer's module is imported."""
    found, shown = [], flag
    for name in OPTIMIZERS:
        for option in optimizer_options(name):
            if flag == option.flag or (option.type is bool and flag == f"--no-{option.flag[2:]}"):
                found.append(name)
                shown = f"--[no-]{option.flag[2:]}" if option.type is bool else option.flag
    return shown, found


def docstring_args(doc: str) -> dict[str, str]:
    r"""``{name: first sentence}`` of a Google-style docstring's ``Args:`` section, in plain text
    (reST roles and literals unwrapped; ``a, b: text`` gives both names the text)."""
    lines = inspect.cleandoc(doc).splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == "Args:")
    except StopIteration:
        return {}
    entries: dict[str, list[str]] = {}
    indent, current = None, None
    for line in lines[start + 1:]:
        if not line.strip():
            continue
        width = len(line) - len(line.lstrip())
        if indent is None:
            indent = width
        if width < indent:
            break  # the next section
        match = re.match(r"([\w*, ]+):\s*(.*)", line.strip()) if width == indent else None
        if match:
            current = [n.strip() for n in match[1].split(",")]
            for n in current:
                entries[n] = [match[2]]
        elif current:
            for n in current:
                entries[n].append(line.strip())
    return {n: _first_sentence(" ".join(words)) for n, words in entries.items() if not n.startswith("*")}


def _first_sentence(text: str) -> str:
    text = re.sub(r":\w+:`~?([^`]+)`", lambda m: m[1].split(".")[-1], text)  # :class:`~a.b.C` -> C
    text = text.replace("``", "")
    depth, end = 0, len(text)
    for i, c in enumerate(text):  # the first ". " outside parentheses
        depth += (c in "([") - (c in ")]")
        if c == "." and depth == 0 and (i + 1 == len(text) or text[i + 1] == " "):
            end = i + 1
            break
    return text[:end].strip()


def _kind(annotation: Any) -> type | None:
    """``int``, ``float``, ``str`` or ``bool`` for an annotation of one of them (or ``X | None``)."""
    if isinstance(annotation, str):  # postponed (from __future__ import annotations)
        names = [a.strip() for a in annotation.split("|") if a.strip() != "None"]
        return _TYPES.get(names[0]) if len(names) == 1 else None
    members = [a for a in typing.get_args(annotation) if a is not type(None)] or [annotation]
    return members[0] if len(members) == 1 and members[0] in _TYPES.values() else None
