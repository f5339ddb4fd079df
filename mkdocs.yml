# The documentation site: `make docs` builds it into runs/site/ with `mkdocs build --strict`
# (a warning fails the build). The API reference (docs/reference.md) is generated from the
# docstrings and signatures of the code by mkdocstrings.
site_name: uwcover
site_description: Build and check 3D underwater sensor networks without sensing holes
docs_dir: docs
site_dir: runs/site        # runs/ holds outputs: ignored by git, left out of the sdist
exclude_docs: |
  *.py
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - content.code.copy
  palette:
    - scheme: default
markdown_extensions:
  - admonition
  - tables
  - attr_list
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  # The front page's sections come from README.md (between its `--8<-- [start:NAME]`
  # comments), the scene format from scenes/README.md and the changes from CHANGELOG.md: one
  # copy of each. Paths are relative to the folder `mkdocs build` runs in (the checkout).
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true
validation:
  anchors: warn
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_defaults.py:NamedDefaults
              - docs/griffe_defaults.py:SphinxRoles
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            docstring_style: sphinx
            members_order: source
            merge_init_into_class: true
nav:
  - Home: index.md
  - Using it:
      - Command line: cli.md
      - Python API: python.md
      - Scenes: scenes.md
      - The scene file format: scene-format.md
      - Sites: sites.md
      - Studies: studies.md
      - Rerun recordings: recordings.md
  - What it promises:
      - The verifier: verifier.md
      - The deployment file: deployment.md
      - Reliability: reliability.md
  - What it measures:
      - Fidelity to the paper: fidelity.md
      - Placement: placement.md
      - Shadows: shadows.md
      - Localization: localization.md
      - Speed: speed.md
      - Physics beyond the paper: physics.md
  - The code:
      - API reference: reference.md
      - Code layout: layout.md
      - Changes: changelog.md
