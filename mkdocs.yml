site_name: dp_hev
site_description: Global-optimum baselines for series-HEV energy management (DP over SoC, speed and CVT ratio)
repo_name: dp_hev
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
theme:
  name: material
  features: [navigation.sections, content.code.copy]
plugins:
  - search
  # the notebooks (docs/notebooks links to ../notebooks): rendered as pages; executed only when asked
  # (DP_HEV_DOCS_EXECUTE=true, ~5 min on the coarse grid): the test suite runs them through nbmake already
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: !ENV [DP_HEV_DOCS_EXECUTE, false]
      allow_errors: false
      include_source: true
      cache: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            members_order: source
            show_root_heading: true
            heading_level: 2
hooks:
  - docs/hooks/generated.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model and the OCP: model.md
  - Method:
      - The DP and its error estimate: method.md
      - The continuous optimum: continuous.md
      - Run stores and reliability: store.md
  - How-to:
      - Parameters, scenarios, grids: data.md
      - Bring your own vehicle: vehicle.md
      - Real roads: real-roads.md
      - Drive cycles and extensions: cycles.md
      - Validate and score a controller: controllers.md
      - Train an agent: train-an-agent.md
      - Sweeps and batches on a cluster: sweeps.md
      - Reproduce the paper: reproduce.md
  - Reference:
      - Command line: cli.md
      - Every parameter key: keys.md
      - Every error message: errors.md
      - API: api.md
      - Layout of the code: layout.md
  - Notebooks:
      - About the notebooks: notebooks/README.md
      - Paper figures: notebooks/01_paper_figures.ipynb
      - DP against the continuous optimum: notebooks/02_dp_vs_continuous.ipynb
      - Ratio x speed sweep: notebooks/03_ratio_speed_sweep.ipynb
      - Validate a controller: notebooks/04_validate_a_controller.ipynb
      - A real road: notebooks/05_real_road.ipynb
      - Benchmark a controller: notebooks/06_benchmark_a_controller.ipynb
      - Train an agent (PPO): notebooks/07_train_an_agent.ipynb
  - Performance: performance.md
  - Accelerators (a plan): accelerators.md
  - Known limitations: limitations.md
