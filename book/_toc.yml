# Table of contents of the mergelab book; paths are relative to the repository root.
format: jb-book
root: book/intro
parts:
  - caption: Lessons
    chapters:
      - file: lessons/01_merge_as_cmdp
      - file: lessons/02_fuzzy_cost_limits
      - file: lessons/03_bicycle_mpc
      - file: lessons/04_measuring_policies
      - file: lessons/05_action_shield
      - file: lessons/06_lagrangian_sacd
      - file: lessons/07_baselines_and_ablations
      - file: lessons/08_human_aligned_merging
  - caption: Reference
    chapters:
      - file: docs/modelling
      - file: docs/results
      - file: data/README
