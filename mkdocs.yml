# The documentation site: docs/*.md with mkdocs-material, the README as its home page.
# Build: python -m pip install -e ".[docs]" && mkdocs build --strict (tests/test_docs_site.py
# runs this build; every warning, a broken link or anchor included, fails it).
site_name: modarb
site_description: >-
  Modular reinforcement learning: module classes, SARSA(lambda) training, arbitrators and a
  compiled rollout engine for the predator-prize grid world.
copyright: Copyright (c) 2026 modarb developers, MIT License
docs_dir: docs
theme:
  name: material
  # No web fonts: the site uses the system's fonts and loads nothing from the internet, so it
  # works offline (tests/test_docs_site.py checks that no page loads an external address).
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode
hooks:
  - docs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            merge_init_into_class: true
            heading_level: 3
watch:
  - README.md
  - CHANGELOG.md
  - docs_hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - The grid world: domain.md
  - Module classes and training: modules.md
  - Arbitrators: arbitrators.md
  - Sweeps and storage: sweeps.md
  - Reproducing the thesis: reproduce.md
  - Aggregate statistics: statistics.md
  - Watching an episode: replay.md
  - Playing the task yourself: play.md
  - Demonstrations: demos.md
  - Modular inverse RL: irl.md
  - Measurements:
      - On-policy refinement: refinement.md
      - The optimality gap: optimal.md
      - Deep RL baselines: baselines.md
      - Performance: performance.md
      - Performance log: performance-log.md
  - API reference: api.md
  - Contributing: contributing.md
  - Changelog: changelog.md
