# How planning cost grows with dimension (`cmpbench run scaling`): the implicit chain of OMPL's
# ConstrainedPlanningImplicitChain demo (Kingston, Moll & Kavraki, IJRR 2019) with L = 4 … 20
# balls (ambient dimension 3L = 12 … 60), 2 walls and 1 extra constraint. The report's scaling
# section plots success and median time against 3L per planner and fits a growth exponent.
#
# Sized to finish in about 25 minutes with --jobs 2 on a 2-core CPU: 2 test queries per
# length, sampling planners 5 repetitions each (10 attempts per planner and length),
# deterministic ones once; one budget of 10 s for every planner and length, so a failure costs
# the same everywhere — and at the larger lengths most attempts are failures, which is what
# bounds the suite's time (a failure costs the full budget). The learned planners run only on
# the lengths with a committed checkpoint (trained on the CPU; the report names the lengths
# without one and why).
# The atlas and tangent-bundle rows use the range OMPL's constrained demos give RRT-Connect on
# those spaces (range: rho_s, the atlas's sampling radius); the projected rows keep OMPL's default.
name: scaling
split: test
base_seed: 0
threads: 1
budget_s: 10
queries: test-0:2
groups:
  - name: chain
    scenarios: [chain-l4-w2-e1-v1, chain-l5-w2-e1-v1, chain-l6-w2-e1-v1, chain-l8-w2-e1-v1, chain-l12-w2-e1-v1,
                chain-l16-w2-e1-v1, chain-l20-w2-e1-v1]
    planners:
      - {id: cbirrt, repetitions: 5}
      - {id: cbirrt, params: {shortcut_iterations: 0}, repetitions: 5}
      - {id: ompl-rrtconnect, params: {space: projected}, repetitions: 5}
      - {id: ompl-rrtconnect, params: {space: atlas, range: rho_s}, repetitions: 5}
      - {id: ompl-rrtconnect, params: {space: tangent-bundle, range: rho_s}, repetitions: 5}
      - {id: euclid-tangent}
  - name: chain-learned
    scenarios: [chain-l4-w2-e1-v1]
    planners:
      - {id: cntfields}
      - {id: compnetx, repetitions: 5}
