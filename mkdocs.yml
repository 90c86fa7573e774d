# The documentation site (`make docs`): mkdocs-material with mkdocstrings. mkdocs because the docs are
# already Markdown (README, docs/*.md) and mkdocstrings renders the API from the docstrings by static
# analysis (griffe), without importing Numba kernels; Sphinx would mean converting every page to reST
# or adding MyST. The sources are assembled by segdrop/cli/docgen.py into build/site-src.
site_name: segdrop
site_description: Oseen-dynamics simulator and sweep runner for falling suspension droplets
docs_dir: build/site-src
site_dir: build/site
strict: true
theme:
  name: material
  font: false  # no web fonts fetched from Google: the site renders offline (tests/integration/test_docs.py)
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - tables
  - admonition
  - toc: {permalink: true}
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy  # Parameters / Returns sections render as tables
            show_source: false
            show_signature_annotations: true
            filters: ["!^_"]
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
nav:
  - Getting started: index.md
  - Tutorials: tutorials.md
  - Reference:
      - Config: reference/config.md
      - CLI: reference/cli.md
      - Python API: reference/api.md
  - Physics:
      - Specification: spec.md
      - Decisions: decisions.md
      - Numerics: numerics.md
      - Validation: validation.md
      - Dense droplets: validation-dense.md
      - Walls: validation-walls.md
      - Reproduction of the thesis: reproduction.md
      - The thesis's experiments: experiments.md
      - The experiments inside their vessel: experiments-vessel.md
      - Pignatel et al.: experiments-pignatel.md
      - "Break-up at finite Re: the Re_c ladder": experiments-breakup.md
  - Performance:
      - Performance: performance.md
      - Scaling: scaling.md
  - Clusters: cluster.md
