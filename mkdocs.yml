# The documentation site: `make docs` builds it into site/ with --strict (CI too), so a broken link,
# a missing page, a missing snippet or an unresolved API reference fails the build.
site_name: SemiQuad Studio
site_description: Gaits of underactuated walking robots with virtual holonomic constraints and transverse linearization
repo_url: https://github.com/semiquad/semiquad-studio
edit_uri: ""
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            # The docstrings' Args/Attributes sections are prose in places; their parsing hints are not errors.
            docstring_options:
              warnings: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: true
            heading_level: 2
            merge_init_into_class: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The chain, stage by stage: concepts.md
      - Equation index: equations.md
      - Thesis errata: thesis-errata.md
      - Architecture: architecture.md
  - Guides:
      - The studio: studio.md
      - Control: control.md
      - Comparing controllers: compare.md
      - Walking: walking.md
      - MuJoCo and robustness: mujoco.md
      - Robot parameters: identification.md
      - Example robots: example-robots.md
  - File formats:
      - Robot file: robot-file.md
      - Gait file: gait-file.md
      - Recording file: recording-file.md
      - Identification targets: targets-file.md
  - Gallery: gallery.md
  - Benchmarks: benchmarks.md
  - API reference:
      - semiquad.model: api/model.md
      - semiquad.vhc: api/vhc.md
      - semiquad.control: api/control.md
      - semiquad.walk: api/walk.md
      - semiquad.engine: api/engine.md
      - semiquad.synthesis: api/synthesis.md
  - Safety and limits: limits.md
  - Development:
      - Browser tests: browser-testing.md
      - Changelog: changelog.md
