# The documentation site: `mkdocs build --strict` (tests/test_docs.py runs it; .ci/run through
# the test suite). Nothing is fetched at build or view time: no web fonts, no analytics, no
# plugin that downloads.
site_name: dpfractal
site_description: The double pendulum flip-time fractal, computed on dask.distributed into zarr
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false
# The hooks are code, not pages.
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/generated.py

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
  palette:
    - scheme: default
      primary: deep purple

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_style: google
            show_signature_annotations: true
            separate_signature: true

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.details

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Tutorial:
      - tutorial/index.md
      - Your first map: tutorial/first-map.md
      - Zooming into a bud: tutorial/bud-zoom.md
      - The explorer: tutorial/explorer.md
      - In a notebook: tutorial/notebook.md
  - How-to:
      - Run on a cluster: how-to/clusters.md
      - Use object storage: how-to/object-storage.md
      - Extend a map to a longer horizon: how-to/extension.md
      - Map chaos indicators: how-to/chaos-maps.md
      - Flag the cells not to trust: how-to/certainty.md
      - Make videos: how-to/videos.md
      - Pictures, pyramids and tiles: how-to/pictures.md
      - Measure the boundary's dimension: how-to/dimension.md
      - Sweep a physical parameter: how-to/sweeps.md
  - Reference:
      - Command line: reference/cli.md
      - Job file: reference/job-schema.md
      - pipeline.pictures: reference/pictures-api.md
      - Store format: reference/store-format.md
      - Faults and exit statuses: reference/reliability.md
      - Where things are: reference/code-map.md
  - Explanation:
      - Physics: explanation/physics.md
      - The kernel's design: explanation/kernel-design.md
      - Accuracy: explanation/accuracy.md
      - Performance: explanation/performance.md
      - Kernel performance: explanation/kernel-performance.md
      - Trig-free kernel: explanation/trig-free.md
      - The boundary and Heyl's fat fractal: explanation/fractal-boundary.md
  - Development: development.md

# No "Made with Material" link in the footer: the site points nowhere outside itself.
extra:
  generator: false
