# The documentation site: `make docs` builds it into site/ with `mkdocs build --strict`, so that
# a broken link or anchor, a docstring the API reference cannot parse, a documented object
# without a docstring (docs/hooks.py) or a tutorial cell that raises fails the build.
site_name: ciliahop
site_description: Simulator and design toolkit for ciliary micro-hopping robots (Nagaoka & Yoshida, IROS 2013)
site_dir: site
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      toggle: { icon: material/weather-night, name: Dark mode }
    - scheme: slate
      toggle: { icon: material/weather-sunny, name: Light mode }

nav:
  - Home: index.md
  - Tutorial: tutorial.ipynb
  - The model: model.md
  - Numerics: numerics.md
  - Config reference: config.md
  - Small bodies: sites.md
  - Results: results.md
  - Experiments: experiments.md
  - Design exploration: design.md
  - Control: control.md
  - Seeing a run: visual.md
  - Performance: performance.md
  - API reference:
      - Simulation: api/simulation.md
      - Design: api/design.md
      - Experiments: api/experiments.md

# The tutorial's source is docs/tutorial.md (a jupytext notebook); `make notebook` executes it
# into docs/tutorial.ipynb, which the site renders with its outputs. The figure script and the
# hook are no pages.
exclude_docs: |
  tutorial.md
  hooks.py
  figures/*.py

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

hooks:
  - docs/hooks.py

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
      execute: false
      include: ["*.ipynb"]
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: google
            # Several docstrings document related parameters together ("preset, config,
            # overrides: ..."), which griffe cannot match to the signature; the signatures
            # carry the types.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            docstring_section_style: list
            heading_level: 2
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_if_no_docstring: false
            show_signature_annotations: true
            separate_signature: true
            line_length: 88
            signature_crossrefs: true
            merge_init_into_class: true
            members_order: source
            filters: ["!^_"]
