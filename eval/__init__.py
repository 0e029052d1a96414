"""surfbench metrics: geometry (`eval.geometry`), images (`eval.image`), protocols
(`eval.protocols`), samplers (`eval.sampling`) and metric metadata (`eval.metadata`).

Import submodules explicitly (`from eval.geometry import evaluate_mesh`); never `import eval` bare,
which names Python's builtin. This package imports neither `recon`, `synthetic` nor `ablations`.
"""
