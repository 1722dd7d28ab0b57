# The API reference, from the docstrings: mkdocs build --strict (CI builds it; the narrative
# documentation is the Markdown beside it in docs/, read on the forge).
site_name: iiobs API reference
docs_dir: docs/api
site_dir: build/api-docs
theme: readthedocs
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - index.md
  - The robot model: model.md
  - Estimators: estimators.md
  - Realism: realism.md
  - Teleoperation: teleop.md
  - Live teleoperation: live.md
  - Scenarios: scenario.md
  - Studies: studies.md
  - Errors, tables, files: errors.md
