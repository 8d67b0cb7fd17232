"""The base layer: infrastructure every stage may import.

``models``, ``identification``, ``design`` and ``runtime`` may import this package (and
:mod:`frictionlab.errors`), never the CLI/pipeline layer on top
(``docs/architecture.md``, "Layers and imports"; ``tests/test_import_rules.py``).
It holds no physics and no knowledge of the stages, only I/O:

- :mod:`~frictionlab.io.record`: the log record :class:`~frictionlab.io.record.Log` and
  :class:`~frictionlab.io.record.LogError`;
- :mod:`~frictionlab.io.validation`: the column checks (finite, increasing time,
  plausible ranges, time base);
- :mod:`~frictionlab.io.readers` / :mod:`~frictionlab.io.writer`: CSV and Parquet logs;
- :mod:`~frictionlab.io.ingest`, :mod:`~frictionlab.io.channels`,
  :mod:`~frictionlab.io.mdf`: real measurement files, channel maps, MDF4;
- :mod:`~frictionlab.io.input_files` / :mod:`~frictionlab.io.output_files`: bounded
  reads, atomic writes and owned output folders;
- :mod:`~frictionlab.io.yaml_files`: the generic YAML <-> dataclass loader and saver;
- :mod:`~frictionlab.io.figures`: saving a matplotlib figure atomically;
- :mod:`~frictionlab.io.version`: the package version.

It imports only itself, :mod:`frictionlab.errors` and the log schema
:mod:`frictionlab.models.signals` (pure data without imports).
"""
