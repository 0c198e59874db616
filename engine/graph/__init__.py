"""Formation graphs: Henneberg families, the rigidity matrix, the pebble game, the
certificate, and the resolution of a scenario's ``[graph]`` (docs/model.md §1, §6)."""
