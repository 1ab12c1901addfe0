site_name: pz-activetrack
site_description: >-
  Multi-agent active visual tracking with two e-puck robots in SAPIEN, as a PettingZoo ParallelEnv
docs_dir: docs
exclude_docs: |
  hooks/
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
    - navigation.top
    - toc.follow

nav:
  - Overview: index.md
  - Installation: installation.md
  - The environment: environment.md
  - Setups and targets: setups.md
  - Teams: teams.md
  - Training: training.md
  - Evaluation: evaluation.md
  - Benchmark: benchmark.md
  - Leaderboard: leaderboard.md
  - Datasets: datasets.md
  - Imitation: imitation.md
  - Results: results.md
  - "Results: adversaries": results-adversaries.md
  - "Results: the benchmark": results-benchmark.md
  - Learned and adversarial targets: adversarial.md
  - Hardening and the arms race: hardening.md
  - MARL libraries: marl.md
  - "Both agents at once (RLlib)": selfplay.md
  - Performance: performance.md
  - API reference: api.md
  - Changelog: changelog.md

hooks:
  - docs/hooks/pz_docs.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 3

markdown_extensions:
  - tables
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path:
        - !relative $config_dir
      check_paths: true
