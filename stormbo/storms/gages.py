r"""The rain gages of a SWMM network, read from its ``.inp``: which series each reads
(:func:`rain_gages`), where each stands (:func:`gage_coordinates`), which ones some
subcatchment reads (:func:`gages_in_use`), and a copy of the network whose gages read
series of their own (:func:`own_series`, for storms that vary in space).

This module imports numpy only.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

from stormbo.engine.inp import sections, tokens

__all__ = ["gage_coordinates", "gages_in_use", "own_series", "rain_gages"]


def rain_gages(inp: str | os.PathLike) -> dict[str, str | None]:
    r"""The rain gages of a network and the TIMESERIES each reads.

    Args:
        inp: Path of the ``.inp``.

    Returns:
        ``{gage id: series name}`` in file order (None for a gage reading a FILE).
    """
    lines = Path(inp).read_text(errors="replace").splitlines()
    gages = {}
    for i in sections(lines).get("RAINGAGES", []):
        words = tokens(lines[i])
        if words:
            gages[words[0]] = words[5] if len(words) >= 6 and words[4].upper() == "TIMESERIES" else None
    return gages


def gage_coordinates(inp: str | os.PathLike) -> dict[str, tuple[float, float]]:
    r"""``{gage id: (x, y)}`` of the network's ``[SYMBOLS]`` (the map coordinates of its gages).

    Args:
        inp: Path of the ``.inp``.
    """
    lines = Path(inp).read_text(errors="replace").splitlines()
    out = {}
    for i in sections(lines).get("SYMBOLS", []):
        words = tokens(lines[i])
        if len(words) >= 3:
            out[words[0]] = (float(words[1]), float(words[2]))
    return out


def gages_in_use(inp: str | os.PathLike) -> list[str]:
    r"""The rain gages some subcatchment of the network reads (``[SUBCATCHMENTS]``' second
    column), in the order of :func:`rain_gages`."""
    lines = Path(inp).read_text(errors="replace").splitlines()
    used = {tokens(lines[i])[1] for i in sections(lines).get("SUBCATCHMENTS", []) if len(tokens(lines[i])) >= 2}
    return [g for g in rain_gages(inp) if g in used]


def own_series(base_inp, path, gages: Sequence[str]) -> Path:
    """Write ``base_inp`` to ``path`` with each of ``gages`` reading a series ``STORM_<id>``
    (written next by ``write_rain``)."""
    lines = Path(base_inp).read_text().splitlines()
    for i in sections(lines).get("RAINGAGES", []):
        words = tokens(lines[i])
        if words and words[0] in gages:
            lines[i] = " ".join(words[:5] + [f"STORM_{words[0]}"] + words[6:])
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path
