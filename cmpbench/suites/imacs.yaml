# The constrained-planning problems of the IMACS framework (Kingston, Moll & Kavraki, "Exploring
# implicit spaces for constrained sampling-based planning", IJRR 2019), as OMPL's
# demos/constraint define them (`cmpbench run imacs`):
#
# - chain: the implicit chain with 5 balls and 2 walls, with 1 to 4 extra equality constraints
#   (codimension 6 to 9 in ambient dimension 15); every query crosses both walls, as the demo's
#   own query ompl-0 (the first of each set) does;
# - parallel: four chains of three balls sharing one platform (OMPL's implicit parallel
#   mechanism); queries at least as long as the demo's own, ompl-0 first;
# - torus-maze: a point on a torus through a seeded maze on its (θ, φ) square, sizes 4 and 8;
#   queries at least half the maze's width apart through the maze, its diameter first. Size 16
#   waits for its witnesses (cbirrt needs 3-5 min per query there; scenarios/docs/torus-maze.md).
#
# 20 test queries per scenario, each with a certified witness path (scenarios/witnesses/), one
# attempt per query with its own seed, so every (scenario, planner) cell has 20 attempts.
# One budget of 10 s per query everywhere, not 30 s: a failure costs the whole budget, and at
# 30 s the two suites would need about 6 h of --jobs 2 on a 2-core machine, most of it OMPL's
# atlas and tangent-bundle time-outs (scenarios/docs/chain.md, "Budget").
# The atlas and tangent-bundle rows use the range OMPL's constrained demos give RRT-Connect on
# those spaces (range: rho_s, the atlas's sampling radius); the projected rows keep OMPL's default. The learned planners run where a
# checkpoint is committed (trained on the CPU).
name: imacs
split: test
base_seed: 0
threads: 1
budget_s: 10
queries: "0:20"
groups:
  - name: imacs
    scenarios: [chain-l5-w2-e1-v2, chain-l5-w2-e2-v2, chain-l5-w2-e3-v2, chain-l5-w2-e4-v2, parallel-l3-c4-v2,
                torus-maze-n4-v1, torus-maze-n8-v1]
    planners:
      - {id: cbirrt}
      - {id: cbirrt, params: {shortcut_iterations: 0}}
      - {id: ompl-rrtconnect, params: {space: projected}}
      - {id: ompl-rrtconnect, params: {space: atlas, range: rho_s}}
      - {id: ompl-rrtconnect, params: {space: tangent-bundle, range: rho_s}}
      - {id: euclid-tangent}
  - name: imacs-learned
    scenarios: [chain-l5-w2-e1-v2]
    planners:
      - {id: cntfields}
      - {id: compnetx}
  - name: imacs-learned-torus
    scenarios: [torus-maze-n4-v1, torus-maze-n8-v1]
    planners:
      - {id: cntfields}
