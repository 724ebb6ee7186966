"""Built-in column maps of recording layouts (TOML; see :class:`mocapdb.io.recording.ColumnMap`)."""
