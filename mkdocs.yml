site_name: deepcov
site_description: Camera coverage planning with ray tracing and reinforcement learning
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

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
            members_order: source
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Reference:
      - The world: world.md
      - The 3D world: world3d.md
      - Several cameras: team.md
      - Continuous actions: continuous.md
      - Continuous actions in 3D: continuous3d.md
      - Plan my mesh: plan.md
      - Objects and cases: objects.md
      - Observations: observations.md
      - Tabular Q-learning: tabular.md
      - The DQN: dqn.md
      - Training and metrics: metrics.md
      - Sweeps: sweeps.md
      - Command line: cli.md
      - Reliability: reliability.md
      - Python API: api.md
  - Results: results.md
  - Notebooks: notebooks.md
  - Journal: journal.md
  - API:
      - deepcov.util: api/util.md
      - deepcov.sim: api/sim.md
      - deepcov.sim3d: api/sim3d.md
      - deepcov.envs: api/envs.md
      - deepcov.runs: api/runs.md
      - deepcov.eval: api/eval.md
      - deepcov.figures: api/figures.md
      - deepcov.learners: api/learners.md
      - deepcov.experiments: api/experiments.md
      - deepcov.worlds: api/worlds.md
      - deepcov.cli: api/cli.md
