# The docs site: `make docs` regenerates the reference pages from the code, then builds it
# (strict: a broken link or a page missing from the nav fails). CI builds it too.
site_name: quadsweep
site_description: RL attitude controllers for the Crazyflie, swept and judged by robust STL
docs_dir: docs
site_dir: site
strict: true
# An experiment's note is reached from the experiments' index, not the nav; its table code
# renders the docs' tables and is no page.
not_in_nav: |
  /experiments/*/note.md
exclude_docs: |
  *.py
validation:  # under strict, a warning fails the build: broken links and anchors too
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - admonition
  - tables
  - toc: {permalink: true}
  - pymdownx.superfences
  - pymdownx.highlight
nav:
  - Home: index.md
  - Guides:
      - Your own grid: grids.md
      - Reports and dashboards: reports.md
      - The worst case: falsification.md
      - The proof beside it: verification.md
      - Early stopping and the bill: bill.md
      - On a Ray cluster: cluster.md
      - Reproducing the paper: paper.md
      - The study's tables: study/tables.md
      - The study's log: study/log.md
      - Flying it (firmware export): firmware.md
      - Training recipes: recipes.md
  - How it works:
      - Physics and conditions: physics.md
      - The STL language: stl.md
      - One trial: trial.md
      - The experiment database: database.md
      - Reliability: reliability.md
      - Benchmarks: benchmarks.md
      - Experiments: experiments/index.md
      - Layout: architecture.md
  - Reference:
      - Grid: reference/grid.md
      - CLI: reference/cli.md
      - Database: reference/database.md
      - Model presets: reference/presets.md
