"""Peers: the same closed loop as a user would write it with numba or JAX (benchmarks only).

Each peer integrates the whole loop of docs/model.md §2–3 with a fixed-step classical RK4,
written independently of the engine from the equations, and is checked against the
reference's right-hand side (`engine.model.rhs`) before it is timed (`check_peer`). They
need the ``peers`` extra (numba, jax).
"""
