r"""Where the runs of a comparison are kept: the experiment's table for good, a scratch directory
while a run is under way.

A run of :func:`~stormbo.experiments.compare` persists every evaluation as it goes in
``OUT/runs/OPTIMIZER-SEED/`` (:mod:`stormbo.optim.log`). Once it finishes it is packed into
the experiment's table (:mod:`stormbo.experiments.store`: ``evaluations.csv.gz`` and
``runs.json``, in ``OUT`` or a directory above it shared by several comparisons) and its
scratch directory is removed; runs left unfinished (a kill, a lost cluster) are packed too,
their directories kept. Hence a repeated command, or a fresh clone of a repository that holds
only the tables:

- reads a finished run back from the table (nothing simulated);
- unpacks an unfinished run (or one to extend to a larger budget) into its scratch
  directory, where its optimizer resumes it without simulating again what the table holds.
"""

from __future__ import annotations

import json
import shlex
import shutil
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from stormbo.experiments import store
from stormbo.optim.log import default_names

__all__ = ["Saved"]


class Saved:
    r"""The saved runs of one comparison (nothing is saved when ``out`` is None).

    Args:
        out: The comparison's directory (its scratch runs in ``out/runs``), or None.
        record: The table's directory, ``out`` or above it (default ``out``).
        key: The keys every run of this comparison shares (``problem`` and the experiment's
            own, e.g. ``policy``); ``optimizer`` and ``seed`` complete them.
        names: The names of the decision's columns (an env's ``decision_names``); a run
            whose decision has one more column (a risk run's storm) adds ``storm``.
    """

    def __init__(self, out: str | Path | None, record: str | Path | None, key: Mapping[str, Any],
                 names: Sequence[str]):
        self.out = None if out is None else Path(out).resolve()
        self.store = self.out if record is None or out is None else Path(record).resolve()
        if self.out is not None and not self.out.is_relative_to(self.store):
            raise ValueError(f"the table's directory {self.store} must hold the comparison's {self.out}")
        self.base, self.names = dict(key), list(names)
        there = self.store is not None and (self.store / store.RUNS).exists()
        self.experiment = store.read(self.store) if there else None

    def key(self, optimizer: str, seed: int) -> dict:
        """The run's keys in the table."""
        return {**self.base, "optimizer": optimizer, "seed": int(seed)}

    def where(self, optimizer: str, seed: int) -> Path | None:
        """The run's scratch directory."""
        return None if self.out is None else self.out / "runs" / f"{optimizer}-{seed}"

    def _record(self, optimizer: str, seed: int) -> dict | None:
        if self.experiment is None:
            return None
        try:
            return store.find(self.experiment.runs, self.key(optimizer, seed))
        except KeyError:
            return None

    def _in_scratch(self, optimizer: str, seed: int) -> bool:
        where = self.where(optimizer, seed)
        return where is not None and (where / "run.json").exists()

    def config(self, optimizer: str, seed: int) -> dict | None:
        """The saved run's settings (``run.json``): its scratch directory's, else the table's, else None."""
        if self._in_scratch(optimizer, seed):
            return json.loads((self.where(optimizer, seed) / "run.json").read_text())
        record = self._record(optimizer, seed)
        return None if record is None else dict(record["run"])

    def finished(self, optimizer: str, seed: int, budget: int, flagged: Callable[[float], bool]) -> dict | None:
        r"""The run as :func:`~stormbo.experiments.compare.run_one` returns it, read from the
        table when it holds the run finished at ``budget`` (and no scratch directory a newer
        state of it), else None."""
        record = self._record(optimizer, seed)
        if self._in_scratch(optimizer, seed) or record is None or record["result"] is None:
            return None
        rows = store.rows(self.experiment, record["key"])
        if int(record["run"]["budget"]) != budget or len(rows) != budget:
            return None
        result = record["result"]
        history = pd.DataFrame({"evaluation": rows["evaluation"], "y": rows["y"],
                                "best_so_far": np.minimum.accumulate(rows["y"].to_numpy())})
        logged = record.get("logged") or default_names(len(record["decision"]))  # as the run's own history names them
        for name, column in zip(record["decision"], logged):
            history["storm" if name == "storm" else column] = rows[name]
        history["seconds"] = rows["seconds"]
        history["continuity_error"] = rows["continuity_error"]
        history["flagged"] = [bool(flagged(e)) for e in rows["continuity_error"]]
        history["flooding_outside"] = rows["flooding_outside"]
        return {"history": history.to_dict("list"), "best_x": result["best_x"], "best_y": result["best_y"],
                "recommended_x": result["recommended_x"], "seconds": float(rows["seconds"].sum()), "n_simulated": 0}

    def restore(self, optimizer: str, seed: int) -> None:
        """Unpack the table's evaluations of an unfinished run (or one to extend) into its
        scratch directory, unless that directory holds the run already."""
        if self._record(optimizer, seed) is not None and not self._in_scratch(optimizer, seed):
            store.unpack(self.store, self.key(optimizer, seed), self.where(optimizer, seed))

    def _decision(self, run_dir: Path) -> list[str]:
        dim = int(json.loads((run_dir / "run.json").read_text())["dim"])
        return self.names + ["storm"] if dim == len(self.names) + 1 else self.names

    def _save(self, pairs: Iterable[tuple[str, int]], invocation: Mapping[str, Any] | None = None) -> None:
        runs = [(self.where(o, s), self.key(o, s), self._decision(self.where(o, s))) for o, s in pairs]
        self.experiment = store.save(self.store, runs, invocation)

    def finish(self, optimizer: str, seed: int) -> None:
        """Pack a finished run into the table and remove its scratch directory."""
        if self.out is None:
            return
        self._save([(optimizer, seed)])
        shutil.rmtree(self.where(optimizer, seed))

    def keep_unfinished(self, pairs: Iterable[tuple[str, int]]) -> None:
        """Pack the runs of ``pairs`` still in scratch (unfinished) into the table, keeping their
        directories: the table holds every evaluation made."""
        if self.out is not None:
            left = [(o, s) for o, s in pairs if self._in_scratch(o, s)]
            if left:
                self._save(left)

    def invocation(self, simulated: Mapping[tuple[str, int], int], seconds: float) -> None:
        """Record this command in the table's ``invocations``: the runs it simulated (keys),
        how many it read back, its wall time (only if it simulated anything)."""
        ran = [self.key(o, s) for (o, s), n in simulated.items() if n > 0]
        if self.out is None or not ran:
            return
        command = shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv and sys.argv[0] else None
        self._save([], {"command": command, "runs": ran, "simulated": len(ran),
                        "read_back": len(simulated) - len(ran), "seconds": float(seconds)})
