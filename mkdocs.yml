site_name: dualgraph
site_description: Dual-graph multi-UAV task allocation, made runnable
repo_name: dualgraph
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
nav:
  - Home: index.md
  - Design: design.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - CLI and file formats: cli.md
  - Training and experiments: experiments.md
  - Application case: application.md
  - Extending: extending.md
  - Testing: testing.md
  - API reference:
      - api/index.md
      - Physical model: api/physics.md
      - Environment: api/env.md
      - Language: api/language.md
      - Baselines: api/baselines.md
      - Evaluation: api/evaluation.md
      - Policy (nn): api/nn.md
      - Training (rl): api/rl.md
      - Experiments: api/experiments.md
      - Application: api/app.md
  - Changelog: changelog.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            # several parameters documented on one line ("a, b: ...") are not griffe's Google style; the
            # reference renders them as text, so docstring-parsing warnings stay off (links stay strict)
            docstring_options:
              warnings: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: true
            heading_level: 2
            show_submodules: false
            merge_init_into_class: true
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - pymdownx.arithmatex:
      generic: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
