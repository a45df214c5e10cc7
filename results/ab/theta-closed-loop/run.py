import sys, time
import torch; torch.set_num_threads(1)
from stormbo.experiments.control import PolicyProblem
from stormbo.optim import BayesianOptimization

policy, variant, step = sys.argv[1], sys.argv[2], float(sys.argv[3]); seeds = range(int(sys.argv[4]), int(sys.argv[5]))
opts = {"composite": {"composite": True}, "map": {}}[variant]
for s in seeds:
    t = time.perf_counter()
    with PolicyProblem("theta", policy, (("control_step", step),))() as env:
        r = BayesianOptimization(env, budget=30, seed=s, out=f"/tmp/dr/{policy}-{variant}-{int(step)}/seed-{s}", resume=True, progress=False, **opts).run()
    print(policy, variant, step, s, r.best_y, f"{time.perf_counter()-t:.0f}s", flush=True)
