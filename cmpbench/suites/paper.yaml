# The paper's experiments (`make bench`): every table of C-NTFields (Ni & Qureshi) from raw runs,
# plus the rows that go beyond it.
#
# - manipulator: UR5e moving a cup upright (100 queries) and opening a door (30 queries).
# - geometric: the sequenced manifolds with and without obstacles; the paper's single query is
#   `paper-0`, the other test pairs give statistics over more than one query. Sampling planners
#   run with 10 seeds, as in the paper; deterministic planners once.
# - bunny: the ablation (C-NTFields, P-NTFields, heat method) on 100 surface queries.
# - hard-*: the `hard` split of every scenario (queries chosen by a geometric rule that makes the
#   straight chord fail; scenarios/docs/hard-splits.md), with the same planners and budgets.
#
# The paper's CBiRRT rows come from `cbirrt` (Berenson et al. 2009, with constrained shortcutting
# inside the budget); `cbirrt[shortcut_iterations=0]` is its first solution. OMPL's constrained
# RRT-Connect (projected, atlas) runs beside it under its own name, and on the door also with
# `range` set to the C-space box diagonal (10.88 rad), which OMPL's default range does not reach.
# OMPL's rows use its own discrete motion validator (the default, `motion_validator: discrete`):
# it checks states, and the judge certifies the segments between them, so some of its paths cut
# an obstacle's corner. On the scenarios with obstacles (and geometric-v1, which shares their
# group) projected RRT-Connect also runs with `motion_validator: certified` (every segment
# proven by the scenario's segment check, as `cbirrt` and `compnetx` prove theirs), so the two
# rows side by side show what the edge check is worth and what it costs.
# `euclid-tangent` (the planning loop with no learned field) runs everywhere as the null
# baseline: it shows how much of a learned planner's success the field itself earns;
# `cntfields-oracle` runs the same loop on graph-geodesic travel times: the ceiling of the
# planning rule with a perfect field (on the cup with its spine pushed to 8 cm clearance, as a
# trail that follows a grazing spine within a step grazes the cabinet);
# `cntfields-oracle[graph=labels]` on the cup plans the least-time path of the speed labels
# themselves (obstacles slow, not forbidden): what a network that fitted them perfectly would
# descend (planners/cntfields/RESULTS.md, round 4). `pntfields[steps=plain]` is P-NTFields with its own plain
# gradient steps (the paper evaluates its speed model with the tangential loop).
# Budgets are per query, the same for every planner in a group. The costly arm groups come
# first so that, with --jobs 2, their long shards overlap the rest.
name: paper
split: test
base_seed: 0
threads: 1
groups:
  - name: manipulator
    scenarios: [cup-v1, door-v1]
    planners:
      - {id: ompl-rrtconnect, params: {space: projected}, budget_s: 20}
      - {id: ompl-rrtconnect, params: {space: projected, motion_validator: certified}, budget_s: 20}
      - {id: cbirrt, budget_s: 20}
      - {id: cbirrt, params: {shortcut_iterations: 0}, budget_s: 20}
      - {id: ompl-rrtconnect, params: {space: atlas}, budget_s: 20}
      - {id: compnetx, budget_s: 20}
      - {id: cntfields, budget_s: 20}
      - {id: euclid-tangent, budget_s: 20}
  - name: hard-manipulator
    split: hard
    scenarios: [cup-v1, door-v1]
    planners:
      - {id: ompl-rrtconnect, params: {space: projected}, budget_s: 20}
      - {id: ompl-rrtconnect, params: {space: projected, motion_validator: certified}, budget_s: 20}
      - {id: cbirrt, budget_s: 20}
      - {id: ompl-rrtconnect, params: {space: atlas}, budget_s: 20}
      - {id: compnetx, budget_s: 20}
      - {id: cntfields, budget_s: 20}
      - {id: euclid-tangent, budget_s: 20}
  - name: door-oracle
    scenarios: [door-v1]
    planners:
      - {id: cntfields-oracle, budget_s: 20}
  - name: hard-door-oracle
    split: hard
    scenarios: [door-v1]
    planners:
      - {id: cntfields-oracle, budget_s: 20}
  - name: cup-oracle
    scenarios: [cup-v1]
    planners:
      - {id: cntfields-oracle, params: {clearance_target: 0.08}, budget_s: 20}
      - {id: cntfields-oracle, params: {graph: labels}, budget_s: 20}
  - name: hard-cup-oracle
    split: hard
    scenarios: [cup-v1]
    planners:
      - {id: cntfields-oracle, params: {clearance_target: 0.08}, budget_s: 20}
      - {id: cntfields-oracle, params: {graph: labels}, budget_s: 20}
  - name: door-range
    scenarios: [door-v1]
    planners:
      - {id: ompl-rrtconnect, params: {space: projected, range: 10.88}, budget_s: 20}
  - name: geometric
    scenarios: [geometric-v1, geometric-obstacles-v1]
    planners:
      - {id: cntfields, budget_s: 10}
      - {id: cntfields-oracle, budget_s: 10}
      - {id: euclid-tangent, budget_s: 10}
      - {id: cbirrt, repetitions: 10, budget_s: 10}
      - {id: cbirrt, params: {shortcut_iterations: 0}, repetitions: 10, budget_s: 10}
      - {id: ompl-rrtconnect, params: {space: projected}, repetitions: 10, budget_s: 10}
      - {id: ompl-rrtconnect, params: {space: projected, motion_validator: certified}, repetitions: 10, budget_s: 10}
      - {id: compnetx, repetitions: 10, budget_s: 10}
  - name: hard-geometric
    split: hard
    scenarios: [geometric-v1, geometric-obstacles-v1]
    planners:
      - {id: cntfields, budget_s: 10}
      - {id: cntfields-oracle, budget_s: 10}
      - {id: euclid-tangent, budget_s: 10}
      - {id: cbirrt, repetitions: 10, budget_s: 10}
      - {id: ompl-rrtconnect, params: {space: projected}, repetitions: 10, budget_s: 10}
      - {id: ompl-rrtconnect, params: {space: projected, motion_validator: certified}, repetitions: 10, budget_s: 10}
      - {id: compnetx, repetitions: 10, budget_s: 10}
  - name: bunny
    scenarios: [bunny-v1]
    planners:
      - {id: cntfields, budget_s: 10}
      - {id: pntfields, budget_s: 10}
      - {id: pntfields, params: {steps: plain}, budget_s: 10}
      - {id: heat-method, budget_s: 10}
      - {id: cntfields-oracle, budget_s: 10}
      - {id: euclid-tangent, budget_s: 10}
  - name: hard-bunny
    split: hard
    scenarios: [bunny-v1]
    planners:
      - {id: cntfields, budget_s: 10}
      - {id: pntfields, budget_s: 10}
      - {id: heat-method, budget_s: 10}
      - {id: cntfields-oracle, budget_s: 10}
      - {id: euclid-tangent, budget_s: 10}
