site_name: tracksim
site_description: A 3D physics test bench for path-following controllers of tracked (skid-steer) UGVs
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  *.py

theme:
  name: material
  # the system's fonts: no request to a font service (the site is read offline too, and checked on a closed network)
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    primary: brown
    accent: amber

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
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # "x, y: …" documents two parameters in one entry, as several modules do
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_toc_entry: true
            members_order: source
            heading_level: 2
            show_if_no_docstring: false
            filters: ["!^_"]

validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Your controller: tutorials/your-controller.md
      - Your site: tutorials/your-site.md
      - Your vehicle: tutorials/your-vehicle.md
      - Your logs (rosbag2): tutorials/your-logs.md
      - Sweeps: tutorials/sweeps.md
      - The field check: tutorials/field-check.md
      - Validating the physics: tutorials/validate.md
      - Gymnasium environment: tutorials/gymnasium.md
      - Rendering runs: tutorials/render.md
  - How it works:
      - Track model: how-it-works/track-model.md
      - Terrain and soil: how-it-works/terrain-and-soil.md
      - Sensors and navigation errors: how-it-works/sensors.md
      - Controllers and EKFs: how-it-works/controllers-and-ekfs.md
      - Metrics: how-it-works/metrics.md
      - Architecture: how-it-works/architecture.md
      - Extending tracksim: how-it-works/extending.md
  - Reference:
      - Scenario files: reference/scenario.md
      - Command line: reference/cli.md
      - Python API: reference/api.md
  - Results:
      - Table 3: results/table3.md
      - Field check: results/field-check.md
      - Proper scores and the kinematic baseline: results/scores.md
      - The curve's heading error: results/curve-heading.md
      - Studies: results/studies.md
      - Validation: results/validation.md
      - Performance: results/performance.md
      - Throughput: results/performance-throughput.md
  - What tracksim does not do (yet): limitations.md
  - Changelog: changelog.md

hooks:
  - docs/hooks.py
