# The paper's experiments (`make bench`): every table of C-NTFields (Ni & Qureshi) from raw runs.
#
# - bunny: the ablation (C-NTFields, P-NTFields, heat method) on 100 surface queries.
# - geometric: the sequenced manifolds with and without obstacles; the paper's single query is
#   `paper-0`, the other test pairs give statistics over more than one query. Sampling planners
#   run with 10 seeds, as in the paper; deterministic planners once.
# - manipulator: UR5e moving a cup upright (100 queries) and opening a door (30 queries).
# `euclid-tangent` (the planning loop with no learned field) runs everywhere as the null
# baseline: it shows how much of a learned planner's success the field itself earns.
# On the arm, OMPL's atlas space runs beside the projected one (the paper's CBiRRT): an extra
# row, not in the paper, that shows how much the choice of constrained space matters there.
# Budgets are per query, the same for every planner in a group.
name: paper
split: test
base_seed: 0
threads: 1
groups:
  - name: bunny
    scenarios: [bunny-v1]
    planners:
      - {id: cntfields, budget_s: 10}
      - {id: pntfields, budget_s: 10}
      - {id: heat-method, budget_s: 10}
      - {id: euclid-tangent, budget_s: 10}
  - name: geometric
    scenarios: [geometric-v1, geometric-obstacles-v1]
    planners:
      - {id: cntfields, budget_s: 10}
      - {id: euclid-tangent, budget_s: 10}
      - {id: ompl-rrtconnect, params: {space: projected}, repetitions: 10, budget_s: 10}
      - {id: compnetx, repetitions: 10, budget_s: 10}
  - name: manipulator
    scenarios: [cup-v1, door-v1]
    planners:
      - {id: cntfields, budget_s: 20}
      - {id: euclid-tangent, budget_s: 20}
      - {id: ompl-rrtconnect, params: {space: projected}, budget_s: 20}
      - {id: ompl-rrtconnect, params: {space: atlas}, budget_s: 20}
      - {id: compnetx, budget_s: 20}
