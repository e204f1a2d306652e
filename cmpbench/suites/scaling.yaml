# How planning cost grows with dimension (`cmpbench run scaling`): the implicit chain of OMPL's
# ConstrainedPlanningImplicitChain demo (Kingston, Moll & Kavraki, IJRR 2019), 1 extra
# constraint, on two dials:
#
# - walled: 2 walls, L = 4 … 8 balls (ambient dimension 3L = 12 … 24); every query crosses both
#   walls through their gaps, as the demo's own query ompl-0 does. Longer walled chains are not
#   here: no witness for a crossing query was found there (scenarios/docs/chain.md);
# - wall-free: the same chain and the same kind of queries with no walls, L = 4 … 24 (ambient
#   12 … 72), so that growth with dimension is separated from the walls' difficulty.
#
# 20 test queries per length, each with a certified witness path (scenarios/witnesses/), one
# attempt per query with its own seed: 20 attempts per (scenario, planner) cell. One budget of
# 10 s per query for every planner and length (not 30 s: see the imacs suite and
# scenarios/docs/chain.md, "Budget"), so a failure costs the same everywhere. The report's dials
# section gives success with Wilson intervals, time to solve with its IQR, the growth exponent
# of median time with a bootstrap interval over queries and the largest dimension solved at
# ≥ 50 % per planner. The learned planners run where a checkpoint is committed (trained on the
# CPU; the report names the lengths without one and why).
name: scaling
split: test
base_seed: 0
threads: 1
budget_s: 10
groups:
  - name: walled
    scenarios: [chain-l4-w2-e1-v2, chain-l5-w2-e1-v2, chain-l6-w2-e1-v2, chain-l7-w2-e1-v2, chain-l8-w2-e1-v2]
    planners: &planners
      - {id: cbirrt}
      - {id: cbirrt, params: {shortcut_iterations: 0}}
      - {id: ompl-rrtconnect, params: {space: projected}}
      - {id: ompl-rrtconnect, params: {space: atlas, range: rho_s}}
      - {id: ompl-rrtconnect, params: {space: tangent-bundle, range: rho_s}}
      - {id: euclid-tangent}
  - name: wall-free
    scenarios: [chain-l4-w0-e1-v2, chain-l5-w0-e1-v2, chain-l6-w0-e1-v2, chain-l8-w0-e1-v2, chain-l12-w0-e1-v2,
                chain-l16-w0-e1-v2, chain-l20-w0-e1-v2, chain-l24-w0-e1-v2]
    planners: *planners
  - name: learned
    scenarios: [chain-l5-w2-e1-v2]
    planners:
      - {id: cntfields}
      - {id: compnetx}
