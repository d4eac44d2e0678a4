site_name: pile-task
site_description: A ManiSkill 3 benchmark task in which a Barrett WAM with a BarrettHand clears a pile of unknown objects
docs_dir: docs
site_dir: runs/site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
  palette:
    scheme: default

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_toc_entry: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            show_signature_annotations: false
            separate_signature: true

validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: info
    unrecognized_links: info

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The task: task.md
  - Perception: perception.md
  - Primitives and the grasp bench: primitives.md
  - Agents (and writing one): agents.md
  - Evaluation and statistics: evaluation.md
  - The benchmark suite: suite.md
  - The learning loop: learning.md
  - The decision-level dataset: offline-dataset.md
  - Scale (workers and Ray): scale.md
  - The operator page: operator.md
  - Reliability: reliability.md
  - Shipped data: data.md
  - Architecture: architecture.md
  - Experiments:
      - experiments/index.md
      - Table III: experiments/table3.md
      - The suite's tiers: experiments/suite-tiers.md
      - Grasp bench: experiments/grasp-bench.md
      - Learning curve: experiments/learning-curve.md
      - Online learner: experiments/online-learner.md
      - Outcome-fitted policy: experiments/outcome-policy.md
      - Multi-step policy, a first try: experiments/fqi-first.md
      - Table II held out: experiments/table2-heldout.md
      - Retraining: experiments/retraining.md
      - Ray identity: experiments/ray-identity.md
      - Speed: experiments/speed.md
      - Soaks: experiments/soaks.md
      - Robot model: experiments/robot-model.md
      - Contact offset: experiments/contact-offset.md
      - Rim height: experiments/rim-height.md
      - Perception: experiments/perception.md
      - RL in the simulator: experiments/rl-sim.md
      - Unseen meshes: experiments/unseen-meshes.md
      - Pile layouts: experiments/layouts.md
  - API reference:
      - reference/index.md
      - pile_task, the task: reference/task.md
      - pile_task, perception: reference/perception.md
      - pile_task, interaction: reference/interaction.md
      - agents: reference/agents.md
      - eval: reference/eval.md
      - train: reference/train.md
