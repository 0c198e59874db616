"""Run files (docs/output.md): the layout, the streaming writer, checkpoints, the reader,
the in-Python ``h5clear``, and provenance."""
