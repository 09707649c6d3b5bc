# The documentation site: `mkdocs build --strict` (tests/test_docs.py builds it; any warning fails).
# Hand-written guides sit in docs/, what commands wrote in docs/results/; the API reference is generated
# from the docstrings. Nothing is fetched at build time and the site needs no network to be read.
site_name: quadcosim
site_description: Quadrotor ISMC/PD flight control as FMI 2.0 and 3.0 co-simulation FMUs, wired by SSP
docs_dir: docs
strict: true

theme:
  name: material
  font: false  # the system's fonts: no request to a font service
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

validation:
  omitted_files: warn  # a page missing from the nav fails the strict build
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocs-jupyter:
      include: ["quickstart.ipynb"]
      execute: false  # the tests execute it (tests/test_docs.py); the site shows it as committed
      cache: false  # no .cache/ left in the work tree
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_section_style: table
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_if_no_docstring: false

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Install from a wheel: install.md
  - The quickstart notebook: quickstart.ipynb
  - Guides:
      - The command line: cli.md
      - The Python API: python.md
      - The blocks as FMUs: fmus.md
      - Your own block: own-block.md
      - Comparing the switching functions: compare.md
      - Parameter sweeps on Dask: sweeps.md
      - Reinforcement learning: rl.md
      - What the study found: study.md
      - Our files in other tools: interop.md
      - Blocks we did not write: any-fmu.md
      - Evaluate your own controller: evaluate.md
      - Performance: performance.md
      - Errors: errors.md
  - Reference:
      - The model: model.md
      - Block interfaces: blocks.md
      - Python API: reference/api.md
      - The laws (fmus.core): reference/laws.md
      - Where things are: layout.md
  - Results:
      - The study of the paper's claims: results/study/report.md
      - "Switching functions: the default setting": results/compare/report.md
      - "Switching functions: paper-literal": results/compare/paper-literal/report.md
      - "Switching functions: paper-literal, gain-matched": results/compare/paper-literal-matched/report.md
      - The first robustness sweep: results/robustness/report.md
      - "Scorecards of the built-in controllers":
          - The scorecards: results/evaluate/README.md
          - ISMC (sat): results/evaluate/ismc-sat/scorecard.md
          - Super-twisting: results/evaluate/sta/scorecard.md
          - Matched PID: results/evaluate/pid-matched/scorecard.md
          - LQG: results/evaluate/lqg/scorecard.md
          - INDI: results/evaluate/indi/scorecard.md
      - "Evaluate: a PD attitude controller, quick": results/evaluate/pd-quick/scorecard.md
