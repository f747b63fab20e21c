site_name: bimanual
site_description: Two arms moving an object held between their open palms
repo_name: bimanual
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  font: false  # the system's fonts: no request to Google Fonts (no resource from another host)
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - attr_list
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
extra_javascript:
  # KaTeX is bundled in docs/assets/katex (no resource from another host)
  - assets/katex/katex.min.js
  - assets/katex/contrib/auto-render.min.js
  - javascripts/katex.js
extra_css:
  - assets/katex/katex.min.css
  - stylesheets/extra.css
plugins:
  - search
  - markdown-exec
  - mkdocstrings:
      handlers:
        python:
          options:
            show_source: false
            docstring_style: google
            docstring_options:
              warn_missing_types: false  # Args without annotations (bimanual.contact.palm_components)
            show_root_heading: true
            members_order: source
            filters: ["!^_"]  # no private or special members (__reduce__, ...)
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - 1. The paper's prediction for 1→3: tutorials/paper-prediction.md
      - 2. Swap arms: tutorials/swap-arms.md
      - 3. Local versus global: tutorials/local-versus-global.md
      - 4. Analyse an experiment: tutorials/analyse-experiment.md
      - 5. Costs: tutorials/costs.md
      - 6. Model against recording: tutorials/model-vs-recording.md
      - 7. Sweeps: tutorials/sweeps.md
      - 8. Robot arms in 3-D: tutorials/robot-arms.md
      - 9. What the paper could not explain: tutorials/open-questions.md
  - Concepts:
      - The model: concepts/model.md
      - Friction and the palm: concepts/contact.md
      - Checks a solution passes: concepts/checks.md
      - One NLP per arm structure: concepts/nlp.md
  - Reference:
      - Python API: reference/api.md
      - Internals: reference/internals.md
      - Command line: reference/cli.md
      - File formats:
          - Trial CSV: reference/formats/trial-csv.md
          - C3D and marker map: reference/formats/c3d.md
          - Target sets: reference/formats/targets.md
          - Subject TOML: reference/formats/subject-toml.md
          - system.json: reference/formats/system-json.md
          - Sweep TOML: reference/formats/sweep-toml.md
          - Output files: reference/formats/outputs.md
          - OpenSim exports: reference/formats/opensim.md
  - Troubleshooting: troubleshooting.md
  - Changelog: changelog.md
  - Citation: citation.md
  - Licence: licence.md
