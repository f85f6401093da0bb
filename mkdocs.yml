site_name: SlipRun
site_description: >-
  The SLIP runner with motion tactics of Kitagawa et al. (Appl. Sci. 2025) as a fast simulator,
  Gymnasium environments and tuners.
docs_dir: docs
site_dir: site
strict: true

# the docstrings' Sphinx roles (:func:`...`) as cross-references
hooks:
  - mkdocs_hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # "participant, weights, e_ref_j: ..." documents several parameters in one entry
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            heading_level: 2
            show_signature_annotations: true
            merge_init_into_class: true
            filters: ["!^_"]

nav:
  - Home: index.md
  - Tutorials:
      - Tune your own runner: tutorials/tune-your-own-runner.md
      - Train an agent on SlipRun-v1: tutorials/train-an-agent.md
  - Guides:
      - The model: MODEL.md
      - Tuning a runner: TUNING.md
      - The grid search: GRID.md
      - Benchmarks: BENCHMARKS.md
      - Bad input and failures: RELIABILITY.md
  - API reference:
      - Overview: api/index.md
      - slip_env: api/slip_env.md
      - slip_env.env: api/env.md
      - slip_env.identify: api/identify.md
      - slip_env.population: api/population.md
      - agents: api/agents.md
      - agents.tune: api/tune.md
      - agents.grid: api/grid.md
      - agents.ppo: api/ppo.md
