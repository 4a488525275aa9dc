"""The layer every package of the project imports: atomic files, result files and plots, pose maths.

Nothing here knows about the simulator, the skill or the controller; ``warp_assembly``, ``skill_model``,
``fdcc_batched`` and ``skill_controller`` all build on it, so none of them reaches into another for these.

- :mod:`assembly_common.atomic_io`: writes that a killed process never leaves half done.
- :mod:`assembly_common.results`: JSON and CSV result files, written atomically.
- :mod:`assembly_common.plotting`: a headless pyplot and atomic PNG saving.
- :mod:`assembly_common.pose`: quaternions ``[qw, qx, qy, qz]`` and poses ``[x, y, z, qw, qx, qy, qz]``.
- :mod:`assembly_common.batch`: small batched tensor helpers (norm clipping).
- :mod:`assembly_common.warp_runtime`: Warp started quietly (the scripts' ``verbose=true`` shows it).
"""
