site_name: mrdesign
site_description: Magnetorheological damper design, from the piston drawing to the vibration it removes.
repo_name: mrdesign
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  font: false  # no web fonts: the site reads offline
  features:
    - content.code.copy
    - navigation.sections

# docs/results links to the committed outputs (results/): only their figures belong to the site
exclude_docs: |
  /hooks.py
  /griffe_values.py
  /results/**
  !/results/**/*.png

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

hooks:
  - docs/hooks.py

extra_css:
  - stylesheets/extra.css

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/griffe_values.py:LiteralValuesOnly
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Design-file reference: design-file.md
  - Tutorials:
      - The FEM stage: tutorials/fem.md
      - Damper maps and virtual tests: tutorials/maps.md
      - Fitting the Bouc–Wen model: tutorials/fit.md
      - The washing machine: tutorials/machine.md
      - Semi-active control: tutorials/control.md
      - Pipelines, sweeps and optimisation: tutorials/pipeline.md
      - The whole chain: tutorials/chain.md
  - Theory:
      - Axisymmetric magnetostatics: theory/magnetostatics.md
      - Gap flow: theory/gap-flow.md
      - The modified Bouc–Wen model: theory/bouc-wen.md
      - The machine model: theory/machine.md
      - Control: theory/control.md
      - References: theory/references.md
  - API reference:
      - Overview: api/index.md
      - Materials: api/materials.md
      - Magnetics: api/magnetics.md
      - Gap field: api/gapfield.md
      - Damper: api/damper.md
      - Fit: api/fit.md
      - Machine: api/machine.md
      - Control: api/control.md
      - Pipeline: api/pipeline.md
      - Shared: api/shared.md
  - Changelog: changelog.md
