# The docs site: `pip install -e ".[docs]" && mkdocs build --strict` (CI) or `mkdocs serve` (a local preview).
# A new page: a Markdown file under docs/ and one line under the nav section it belongs to.
site_name: aligncore
site_description: Differentiable JAX simulator for the initial alignment of rotating inertial navigation systems
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
validation:
  omitted_files: info  # a page left out of the nav is still built and found by search
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - User guide:
      - Commands: guide.md
      - Aligning a log that starts moving: coarse_alignment.md
      - More than one machine: distributed.md
      - Scheme design: design.md
  - Results:
      - Simulation and the estimator: results.md
      - Coarse alignment tables: coarse_tables.md
      - Consistency of the log path: log_consistency.md
  - Reliability: reliability.md
  - Performance: performance.md
  - Tests and CI: tests_and_ci.md
