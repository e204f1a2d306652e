# The constrained-planning problems of the IMACS framework (Kingston, Moll & Kavraki, "Exploring
# implicit spaces for constrained sampling-based planning", IJRR 2019), as OMPL's
# demos/constraint define them (`cmpbench run imacs`):
#
# - chain: the implicit chain with 5 balls and 2 walls, with 1 to 4 extra equality constraints
#   (codimension 6 to 9 in ambient dimension 15);
# - parallel: several chains sharing one end effector (OMPL's implicit parallel mechanism);
# - torus-maze: a point on a torus through a seeded maze on its (θ, φ) square, three sizes.
#
# Every applicable planner, as in the scaling suite; sampling planners 3 repetitions of 2 test
# queries, deterministic ones once, one budget of 10 s per query everywhere: about 15 minutes
# with --jobs 2 on a 2-core CPU. The learned planners run where a checkpoint is committed.
# The atlas and tangent-bundle rows use the range OMPL's constrained demos give RRT-Connect on
# those spaces (range: rho_s, the atlas's sampling radius); the projected rows keep OMPL's default.
name: imacs
split: test
base_seed: 0
threads: 1
budget_s: 10
queries: test-0:2
groups:
  - name: imacs
    scenarios: [chain-l5-w2-e1-v1, chain-l5-w2-e2-v1, chain-l5-w2-e3-v1, chain-l5-w2-e4-v1, parallel-l3-c4-v1,
                torus-maze-n4-v1, torus-maze-n8-v1, torus-maze-n16-v1]
    planners:
      - {id: cbirrt, repetitions: 3}
      - {id: cbirrt, params: {shortcut_iterations: 0}, repetitions: 3}
      - {id: ompl-rrtconnect, params: {space: projected}, repetitions: 3}
      - {id: ompl-rrtconnect, params: {space: atlas, range: rho_s}, repetitions: 3}
      - {id: ompl-rrtconnect, params: {space: tangent-bundle, range: rho_s}, repetitions: 3}
      - {id: euclid-tangent}
  - name: imacs-learned
    scenarios: [torus-maze-n8-v1]
    planners:
      - {id: cntfields}
