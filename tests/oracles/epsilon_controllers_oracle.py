"""The oracle for the epsilon controllers: a pystorms 1.0 step loop running the pystorms
authors' constant-flow / equal-filling rule, written here independently of stormbo.

The rule as the authors' ``baseline_controllers/epsilon/evaluate_baseline_controllers.py``
(kLabUM/pystorms, branch ``dev``) runs it: before a step, when the simulated clock's minute
is a multiple of 5 and more than 2 minutes have passed since the last action, read the 11
depths upstream of the dams (pystorms' first 11 states) and the TSS concentration at 001
(its last state); open each dam so that the head over its crest is the target head ``c_i``::

    u_i = 1                                if c_i >= h_i
    u_i = 1 - (h_i - c_i) / H_i            otherwise, clipped to [0, 1]

(``H_i`` the dam's height, the authors' table below); equal filling then moves every
opening towards the mean, except the three most downstream dams, which follow the TSS::

    d = mean(u) - u;  d_i = k * (TSS - 150) for ISD001, ISD004, ISD009;  u = u + g * d

and both floor the openings at 0.09 (and cap them at 1). The settings are passed to
pystorms' ``step`` at every routing step. Run in a subprocess (pystorms allows one scenario
per process)::

    python epsilon_controllers_oracle.py constant-flow 3.3,3.9,...      # 11 heads (ft)
    python epsilon_controllers_oracle.py equal-filling 3.8,...,-0.0107,1.2   # 11 heads, k, g

prints a JSON object with ``value`` (pystorms' ``performance()``) and ``actions`` (how many
times the rule acted). Options reproduce the authors' earlier result files:
``--every-step`` (their version of 2025-01-29, which never updated the time of the last
action, so it acted at every routing step of each fifth minute) and ``--floor 0`` (their
version of 2025-02-20, which clipped equal filling's openings to [0, 1]). ``--inp PATH`` runs
a copy of epsilon's network instead of pystorms' own (e.g. one cut to its first days,
:func:`tests.oracles.cut`).
"""

import argparse
import datetime
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pystorms_oracle import scenario  # noqa: E402  (pystorms' epsilon on a private copy)

# the authors' dam heights (ft), from their script
H = np.array([14.7, 9.0, 14.0, 15.5, 15.5, 15.5, 15.5, 12.25, 15.5, 10.5, 11.5])
DOWNSTREAM = [0, 3, 8]  # ISD001, ISD004, ISD009


def run(controller, params, floor=0.09, every_step=False, inp=None):
    heads = np.array(params[:11])
    k, g = (params[11], params[12]) if controller == "equal-filling" else (None, None)
    with tempfile.TemporaryDirectory() as tmp:
        env = scenario("epsilon", tmp, inp)
        sim = env.env.sim
        last = sim.start_time - datetime.timedelta(days=1)
        u = np.ones(11)
        done, actions = False, 0
        while not done:
            now = sim.current_time
            if now.minute % 5 == 0 and now > last + datetime.timedelta(minutes=2):
                if not every_step:
                    last = now
                actions += 1
                state = env.state()
                for i in range(11):
                    h = state[i]
                    u[i] = 1.0 if heads[i] >= h else 1 - (h - heads[i]) / H[i]
                    u[i] = min(1.0, max(0.0, u[i]))
                if controller == "equal-filling":
                    diff = np.mean(u) - u
                    for i in DOWNSTREAM:
                        diff[i] = k * (state[-1] - 150)
                    u = u + g * diff
                for i in range(11):
                    if u[i] < floor:
                        u[i] = floor
                    elif u[i] > 1.0:
                        u[i] = 1.0
            done = env.step(u.copy())
        return float(env.performance()), actions


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("controller", choices=["constant-flow", "equal-filling"])
    parser.add_argument("params")
    parser.add_argument("--floor", type=float, default=0.09)
    parser.add_argument("--every-step", action="store_true")
    parser.add_argument("--inp", default=None)
    args = parser.parse_args()
    params = [float(p) for p in args.params.split(",")]
    if len(params) != (11 if args.controller == "constant-flow" else 13):
        parser.error(f"{args.controller} takes {11 if args.controller == 'constant-flow' else 13} numbers")
    t0 = time.perf_counter()
    value, actions = run(args.controller, params, args.floor, args.every_step, args.inp)
    print(json.dumps({"value": value, "actions": actions, "seconds": time.perf_counter() - t0}))


if __name__ == "__main__":
    main()
