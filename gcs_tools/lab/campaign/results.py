"""A campaign's results: one table, a row per run (every input, every metric), as a Parquet dataset.

Why Parquet (pyarrow): typed columns (a seed stays an int, a metric a float64 to the last bit, inf and NaN
included, success a bool), so a row read back is the run's inputs exactly and `replay` can rerun it; pandas
(`pd.read_parquet(DIR)`) and Polars (`pl.read_parquet(DIR + "/*.parquet")`) read the folder as one table. CSV
would need every float printed round-trip and would lose the types.
Incremental: finished rows are written as a new part file (`part-NNNNNN.parquet`, written to a temporary name
and renamed, so a part is whole or absent) at least every `flush_s` seconds; a campaign stopped at any instant
keeps every row of the parts written, and `--resume` reruns only the runs without a row. When the campaign
completes the parts are compacted into `runs.parquet` (sorted by run). `_spec.toml` holds the spec the rows came
from; a resume with a different spec is refused.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

SPEC_FILE = "_spec.toml"     # a leading _ : pyarrow, pandas and Polars skip it when reading the folder
FINAL = "runs.parquet"


class ResultsError(ValueError):
    """Results that cannot be used as asked (exist without --resume, come from another spec, are missing)."""


def _write_atomic(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


class ResultStore:
    """The results folder of one campaign. rows are added with add(); flush() writes the buffered ones."""

    def __init__(self, folder: str | Path, spec_text: str, resume: bool = False, flush_s: float = 2.0) -> None:
        self.folder = Path(folder)
        self.flush_s = flush_s
        spec_path = self.folder / SPEC_FILE
        existing = self.parts()
        if existing and not resume:
            raise ResultsError(f"{self.folder} already holds results ({len(existing)} file(s)): "
                               "--resume to finish that campaign, or choose another --results folder")
        if existing and spec_path.is_file() and spec_path.read_text() != spec_text:
            raise ResultsError(f"{self.folder} holds the results of another spec ({spec_path}): "
                               "a resumed campaign must keep its spec")
        self.folder.mkdir(parents=True, exist_ok=True)
        if not spec_path.is_file():
            tmp = spec_path.with_name(f".{SPEC_FILE}.tmp")
            tmp.write_text(spec_text)
            os.replace(tmp, spec_path)
        self.schema = pq.read_schema(existing[0]) if existing else None
        self._buffer: list[dict] = []
        self._last_flush = time.monotonic()
        self._next_part = 1 + max((int(p.stem.split("-")[1]) for p in existing if p.stem.startswith("part-")),
                                  default=0)

    def parts(self) -> list[Path]:
        if not self.folder.is_dir():
            return []
        return sorted(p for p in self.folder.glob("*.parquet") if not p.name.startswith("."))

    def done(self) -> set[int]:
        """Run indices that have a row."""
        return {int(r) for p in self.parts() for r in pq.read_table(p, columns=["run"]).column("run").to_pylist()}

    def add(self, row: dict) -> None:
        self._buffer.append(row)
        if time.monotonic() - self._last_flush >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        if not self._buffer:
            return
        table = pa.Table.from_pylist(self._buffer, schema=self.schema)
        if self.schema is None:
            self.schema = table.schema
        _write_atomic(table, self.folder / f"part-{self._next_part:06d}.parquet")
        self._next_part += 1
        self._buffer.clear()
        self._last_flush = time.monotonic()

    def compact(self) -> Path:
        """All rows in one file, sorted by run; the parts removed (after the whole file is in place)."""
        self.flush()
        parts = self.parts()
        table = load(self.folder)
        final = self.folder / FINAL
        _write_atomic(table, final)
        for p in parts:
            if p != final:
                p.unlink()
        return final


def load(folder: str | Path) -> pa.Table:
    """The results table of a folder (or one Parquet file), sorted by run; a run written twice (a flush that
    landed just before a stop, then resumed) keeps its first row."""
    folder = Path(folder)
    files = [folder] if folder.is_file() else sorted(p for p in folder.glob("*.parquet") if not p.name.startswith("."))
    if not files:
        raise ResultsError(f"{folder}: no results (no .parquet files)")
    tables = [pq.read_table(p) for p in files]
    table = pa.concat_tables(tables, promote_options="default") if len(tables) > 1 else tables[0]
    table = table.sort_by("run")
    runs = table.column("run").to_pylist()
    keep = [i for i, r in enumerate(runs) if i == 0 or runs[i - 1] != r]
    return table.take(keep) if len(keep) != len(runs) else table


def row(folder: str | Path, run: int) -> dict:
    """One run's row as a dict (inputs and metrics)."""
    table = load(folder)
    runs = table.column("run").to_pylist()
    if run not in runs:
        raise ResultsError(f"{folder}: no run {run} (runs {min(runs)}..{max(runs)}, {len(runs)} rows)")
    return table.slice(runs.index(run), 1).to_pylist()[0]
