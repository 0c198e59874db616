"""What is computed from runs: metrics, the paper's claims, engine-vs-reference comparison,
figures, the report and sweeps. Nothing here re-runs a simulation except `compare.validate`,
`report` and `sweep`, which call `engine.runner`."""
