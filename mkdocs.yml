# The docs site: `make docs` builds it into site/ with --strict (warnings are errors).
site_name: bekker
site_description: A Gymnasium environment of a rocker-bogie lunar rover on deformable soil
repo_name: bekker
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    scheme: default

# One `- Title: file.md` line per page (files relative to docs/); with strict, a page in docs/
# that is not listed here, or a listed file that does not exist, fails the build.
nav:
  - Home: index.md
  - Using the environments: usage.md
  - Environments: environments.md
  - Configuration: configuration.md
  - Example scenarios: examples.md
  - Physics: physics.md
  - Validation: validation.md
  - Baselines and the paper: baselines.md
  - The benchmark: benchmark.md
  - Training: training.md
  - Running on a cluster: distributed.md
  - Performance: performance.md
  - The simulator's numerics: simulator.md
  - API reference: api.md
  - Changelog: changelog.md

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

# MathJax renders the physics page's equations in the reader's browser; the build itself needs
# no network.
extra_css:
  - stylesheets/extra.css

extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [bindings/python]
          options:
            docstring_style: google
            # Our docstrings document related parameters together ("width, height: …"), which
            # griffe's Google parser reports as unknown parameters without a type.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

not_in_nav: |
  /scenario.schema.json
