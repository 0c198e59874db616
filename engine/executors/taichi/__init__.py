"""The Taichi executor (docs/engine.md): kernels, their data, and the host loop.

Import `engine.executors.taichi.executor` for `TaichiExecutor`; the kernel modules
(`blocks`, `step`) need Taichi initialised first (`engine.taichi_runtime.ensure_runtime`).
"""
