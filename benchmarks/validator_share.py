"""Where the validator's time goes, on the committed paths of ``results/paper``: the certified
judge, the sampled diagnostic it also records (``sampled_status``) and the margins (d_M on the
densified path). A sample of 40 planned rows per scenario, one torch thread; shares are within
one run, so they hold on a loaded machine too.

    .venv/bin/python benchmarks/validator_share.py
"""
import time, json, numpy as np, pandas as pd, torch
torch.set_num_threads(1)
from cmpbench.registry import make_scenario
from cmpbench.rescore import read_paths_archive
from cmpbench.results import row_key
from cmpbench.validator import validate, sampled_verdict, densify
runs = pd.read_csv('results/paper/runs.csv', dtype={'query_id': str})
paths = read_paths_archive('results/paper')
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
