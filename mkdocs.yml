site_name: pushgrasp
site_description: Push-grasp clearing of cluttered tables in MuJoCo, measured like the paper, beside VPG.
docs_dir: docs
site_dir: build/site
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Results: results.md
  - Training: training.md
  - The simulator: simulator.md
  - Objects beyond boxes: objects.md
  - Metrics: metrics.md
  - On your own robot: robots.md
  - Serving the policy: serve.md
  - The environment in your code: environment.md
  - Operations: operations.md
  - Design and layout: design.md
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
