defaults:
  - study_singular_path
  - _self_
robots: [ur10]
steps: 100
refine_points: 201
