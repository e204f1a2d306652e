# `make docs`: docs/ with an API reference from the docstrings (mkdocstrings' Python handler reads
# the sources with griffe, without importing torch or pybullet) -> build/site/.
site_name: cmpbench
site_description: A benchmark suite for constrained motion planning
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Planner authors:
      - The scenario API: scenario-api.md
      - Adding a planner: adding-a-planner.md
      - Adding a scenario: adding-a-scenario.md
  - Using the benchmark:
      - Running and resuming: running.md
      - Suites and queries: suites.md
      - Result columns and reports: results.md
      - How results are judged: judging.md
      - Scaling out: scaling-out.md
  - The paper reproduction: paper.md
  - API reference: api.md
markdown_extensions:
  - tables
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
