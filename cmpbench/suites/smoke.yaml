# The smoke suite (`make smoke`, < 2 minutes): the analytic sphere with its exact reference
# planner and a baseline that fails where the band is in the way.
name: smoke
split: test
base_seed: 0
budget_s: 5
threads: 1
scenarios: [sphere-v1]
planners:
  - id: great-circle
  - id: straight-projection
    repetitions: 2
