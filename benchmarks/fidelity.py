"""Cheaper SWMM runs (fidelities) against the full one: their cost, and whether they rank decisions as it does.

    nice -n 19 python benchmarks/fidelity.py --scenario gamma [--policy NAME] [--decisions 200] [--seed 0]
    nice -n 19 python benchmarks/fidelity.py --scenario epsilon --decisions 200
    python benchmarks/fidelity.py --scenario epsilon --table-only

A fidelity is an edit of the network's ``[OPTIONS]``: a coarser routing step (``ROUTING_STEP``
x2, x4: SWMM's variable step is capped there; the report step raised to it where shorter), a coarser report step (``REPORT_STEP`` x4:
fewer writes of the binary output), a shorter simulated window (the first half of the
simulation: the objective then misses what happens after it). The same ``--decisions`` random
decisions (Sobol, ``--seed``) are simulated at every fidelity, one process, one at a time;
each row (scenario, policy, seed, fidelity, decision, value, CPU seconds) is appended to
``results/fidelity/evaluations.csv`` as it finishes, so the command resumes where it stopped.
The table (``results/fidelity/agreement.csv``, printed): per fidelity, its cost against the
full run's (ratio of median CPU seconds), Spearman's rank correlation of its values with the
full ones over the decisions, the share of the full run's top 10% that are in its own top
10%, and the full run's rank (percentile) of the decision the fidelity ranks best.
"""

import argparse
import csv
import tempfile
import time
from pathlib import Path

import pandas as pd
from machine import header  # benchmarks/ is on sys.path when run as a script
from scipy.stats import spearmanr

from stormbo.engine.inp import resolve_inp, set_end, set_option, tokens

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "fidelity"
COLUMNS = ["scenario", "policy", "seed", "fidelity", "decision", "value", "seconds"]


def _seconds(text: str) -> float:
    parts = [float(p) for p in text.split(":")]
    return sum(p * 60.0 ** (len(parts) - 1 - i) for i, p in enumerate(parts))


def _hms(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _option(lines: list[str], key: str) -> str:
    for line in lines:
        words = tokens(line)
        if len(words) >= 2 and words[0].upper() == key:
            return words[1]
    raise KeyError(key)


def _duration_minutes(lines: list[str]) -> float:
    import datetime as dt

    def when(date_key, time_key):
        m, d, y = (int(v) for v in _option(lines, date_key).split("/"))
        return dt.datetime(y, m, d) + dt.timedelta(seconds=_seconds(_option(lines, time_key)))

    return (when("END_DATE", "END_TIME") - when("START_DATE", "START_TIME")).total_seconds() / 60.0


def _routing(lines: list[str], factor: float) -> list[str]:
    """The routing step times ``factor``, the report step raised to it if shorter (SWMM's error 195)."""
    step = factor * _seconds(_option(lines, "ROUTING_STEP"))
    lines = set_option(lines, "ROUTING_STEP", _hms(step))
    return set_option(lines, "REPORT_STEP", _hms(max(step, _seconds(_option(lines, "REPORT_STEP")))))


#: name -> edit of the network's lines
FIDELITIES = {
    "full": lambda lines: lines,
    "routing x2": lambda lines: _routing(lines, 2.0),
    "routing x4": lambda lines: _routing(lines, 4.0),
    "report x4": lambda lines: set_option(lines, "REPORT_STEP", _hms(4 * _seconds(_option(lines, "REPORT_STEP")))),
    "first half": lambda lines: set_end(lines, _duration_minutes(lines) / 2.0),
}


def env_at(scenario: str, policy: str | None, fidelity: str, directory: Path):
    """The scenario's env (under ``policy``) on a copy of its network edited to ``fidelity``."""
    from stormbo.control import with_policy
    from stormbo.envs import SWMMEnv
    from stormbo.scenarios import make_env

    base = make_env(scenario, max_workers=0)
    if policy:
        base = with_policy(base, policy, max_workers=0)
    lines = Path(resolve_inp(base.run_inp)).read_text().splitlines()
    path = directory / f"{scenario}-{fidelity.replace(' ', '-')}.inp"
    path.write_text("\n".join(FIDELITIES[fidelity](lines)) + "\n")
    options = {} if base.held else {"control_step": base.control_step}
    return SWMMEnv(path, base.objective, policy=base.policy, fixed=base.fixed or None, name=base.name,
                   max_workers=0, **options)


def measure(args, path: Path) -> None:
    from torch.quasirandom import SobolEngine

    done = set()
    if path.exists():
        old = pd.read_csv(path, keep_default_na=False)
        done = {(r.scenario, r.policy, int(r.seed), r.fidelity, int(r.decision)) for r in old.itertuples()}
    policy = args.policy or ""
    with tempfile.TemporaryDirectory() as tmp, open(path, "a", newline="") as f:
        writer = csv.writer(f)
        if not done and f.tell() == 0:
            writer.writerow(COLUMNS)
        envs = {name: env_at(args.scenario, args.policy, name, Path(tmp)) for name in FIDELITIES}
        X = SobolEngine(envs["full"].dim, scramble=True, seed=args.seed).draw(args.decisions).double().numpy()
        for i, x in enumerate(X):  # decisions outermost: a stopped run has every fidelity of its first ones
            for name, env in envs.items():
                if (args.scenario, policy, args.seed, name, i) in done:
                    continue
                t0 = time.process_time()
                value = float(env.values(x[None, :])[0])
                writer.writerow([args.scenario, policy, args.seed, name, i, repr(value), f"{time.process_time() - t0:.4f}"])
                f.flush()


def agreement(frame: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (scenario, policy, seed), group in frame.groupby(["scenario", "policy", "seed"]):
        wide = group.pivot_table(index="decision", columns="fidelity", values="value")
        cost = group.groupby("fidelity")["seconds"].median()
        full = wide["full"].dropna()
        top = set(full.nsmallest(max(1, len(full) // 10)).index)
        for name in FIDELITIES:
            if name not in wide:
                continue
            both = wide[list(dict.fromkeys(["full", name]))].dropna()
            cheap = both[name]
            own_top = set(cheap.nsmallest(max(1, len(cheap) // 10)).index)
            best = cheap.idxmin()
            rows.append({"scenario": scenario, "policy": policy, "seed": seed, "fidelity": name, "decisions": len(both),
                         "cost": cost[name] / cost["full"], "spearman": spearmanr(both["full"], cheap).statistic,
                         "top10_kept": len(own_top & top) / len(top),
                         "best_percentile": float((both["full"] < both.loc[best, "full"]).mean() * 100)})
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="gamma")
    parser.add_argument("--policy", default=None)
    parser.add_argument("--decisions", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--table-only", action="store_true")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "evaluations.csv"
    if not args.table_only:
        measure(args, path)
    table = agreement(pd.read_csv(path, keep_default_na=False))
    table.to_csv(OUT / "agreement.csv", index=False)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))


if __name__ == "__main__":
    print(header())  # the date, machine and command of the figures below
    main()
