# The documentation site: `make docs` stages docs/ (docs/stage.py) and builds it, offline and
# strict (a warning fails the build), into out/site. The API reference comes from the docstrings.
site_name: aoa-vs
site_description: An angle-of-attack virtual sensor designed with the FP-NARX methodology
docs_dir: out/docs-src
site_dir: out/site
strict: true
theme:
  name: readthedocs          # MkDocs' own theme: no third-party theme to keep up with
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Home: index.md
  - Method: method.md
  - Flight generation: generation.md
  - The aircraft: aircraft.md
  - The measurement chain: simulation.md
  - Identification: identification.md
  - Validation and results: validation.md
  - Flight-test data: flight-test.md
  - Vane monitor: monitor.md
  - On board: onboard.md
  - Python API: api.md
  - Performance: performance.md
  - Repository layout: layout.md
