"""Where the validator's time goes, on the committed paths of ``results/paper``: the certified
judge, the sampled diagnostic it also records (``sampled_status``) and the margins (d_M on the
densified path). A sample of 40 planned rows per scenario, one torch thread; shares are within
one run, so they hold on a loaded machine too. First, from ``runs.csv`` alone, the judge's share
of the bench's worker time: validation over planning, validation, and each worker's start and
setup (counted once per worker, though every row of the worker carries them).

    .venv/bin/python benchmarks/validator_share.py [RUN_DIR]     # default results/paper
"""
import time, json, numpy as np, pandas as pd, torch
torch.set_num_threads(1)
from cmpbench.registry import make_scenario
from cmpbench.rescore import read_paths_archive
from cmpbench.results import row_key
from cmpbench.validator import validate, sampled_verdict, densify
import sys
run_dir = sys.argv[1] if len(sys.argv) > 1 else 'results/paper'
runs = pd.read_csv(f'{run_dir}/runs.csv', dtype={'query_id': str})
workers = runs.groupby('worker_pid')[['setup_s', 'worker_start_s']].first().to_numpy().sum()
total = runs.time_s.sum() + runs.validate_s.sum() + workers
arm = runs.scenario.isin(['cup-v1', 'door-v1'])
print(f"validator share of worker time: {runs.validate_s.sum() / total:.1%} "
      f"({runs.validate_s.sum():.0f} s of {total:.0f} s; arm rows' validation {runs.validate_s[arm].sum():.0f} s)")
paths = read_paths_archive(run_dir)
for sid in ('cup-v1', 'door-v1', 'geometric-obstacles-v1'):
    sc = make_scenario(sid); qs = {q.id: q for s in ('test', 'hard') for q in sc.queries(s)}
    rows = runs[(runs.scenario == sid) & runs.status.isin(['success', 'invalid_path'])].sample(40, random_state=0)
    tv = ts = tm = 0.0
    for rec in rows.to_dict('records'):
        wp = paths[row_key(rec)]; q = qs[rec['query_id']]
        t = time.perf_counter(); validate(sc, q, wp); tv += time.perf_counter() - t
        t = time.perf_counter(); dense = densify(wp, sc.resolution); d = sc.manifold_distance(dense); tm += time.perf_counter() - t
        t = time.perf_counter(); sampled_verdict(sc, q, wp, dense, d); ts += time.perf_counter() - t
    print(f"{sid}: validate {tv/40*1e3:.1f} ms/path; of it margins (d_M densified) {tm/tv:.0%}, sampled diagnostic {ts/tv:.0%}, certification ≈ {1-(tm+ts)/tv:.0%}")
