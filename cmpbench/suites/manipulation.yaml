# Manipulation problems beyond the paper (`cmpbench run manipulation`):
#
# - panda-tray-v1: a 7-DOF Franka Panda carries a tray upright between the shelves of a
#   bookshelf (MotionBenchMaker's bookshelf family, Chamzas et al., RA-L 2022; unconstrained
#   there): 2 orientation equalities, a 5-D manifold in 7-D;
# - dual-ur5e-box-v1: two UR5e arms carry a box rigidly (a closed kinematic chain: the relative
#   pose of the two tool frames is fixed, 6 equalities, a 6-D manifold in 12-D), as in the
#   dual-arm tasks of CoMPNetX (Qureshi et al., T-RO 2021) and CBiRRT (Berenson et al., 2009).
#
# Every planner runs each of the 30 test queries once (so a success rate is over 30 queries),
# one budget of 30 s per query: about 25 minutes with --jobs 2 on a 2-core CPU. The
# learned planners use their committed checkpoints, trained on the CPU with cup-v1's recipes
# (`cmpbench train compnetx|cntfields --scenario <id>`). `cntfields-oracle` is C-NTFields'
# planning loop on a computed field (the free manifold's graph geodesic, its spine pushed to
# 8 cm clearance; `[graph=labels]`: the speed labels' own least-time path), the ceiling of the
# loop with a perfect field and with a perfect fit of the labels.
name: manipulation
split: test
base_seed: 0
threads: 1
budget_s: 30
groups:
  - name: manipulation
    scenarios: [panda-tray-v1, dual-ur5e-box-v1]
    planners:
      - {id: cbirrt}
      - {id: ompl-rrtconnect, params: {space: projected}}
      - {id: ompl-rrtconnect, params: {space: atlas}}
      - {id: ompl-rrtconnect, params: {space: tangent-bundle}}
      - {id: euclid-tangent}
      - {id: compnetx}
      - {id: cntfields}
      - {id: cntfields-oracle, params: {clearance_target: 0.08}}
      - {id: cntfields-oracle, params: {graph: labels}}
