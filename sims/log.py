"""A run's time series: preallocated named columns, saved as Parquet (pyarrow, default) or CSV.

A column holds one scalar or one fixed-length vector per tick. On disk each vector
column ``name`` of width k becomes k flat columns ``name[0] .. name[k-1]``. Parquet keeps
the types: flags (:data:`BOOLEAN`) as booleans, counts (:data:`INTEGER`) as integers, the
QP status as a dictionary-encoded string, the rest as float64 (byte-stream split, then
zstd-compressed).
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from workbench.errors import WorkbenchError

if TYPE_CHECKING:
    import pyarrow as pa

FORMATS = ("parquet", "csv")
BOOLEAN = ("qp_found", "fallback", "plan_found", "done", "clf_failed", "filter_active")
"""Columns the runner and scenarios log as 0/1 floats; saved as booleans."""
INTEGER = ("iterations", "segment", "n_stance", "world_contacts")
"""Columns of whole numbers; saved as int64 (-1 where none)."""


class Log:
    """Named per-tick columns, allocated on the first row.

    Args:
        capacity: the number of ticks to allocate.
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.n = 0
        self._cols: dict[str, np.ndarray] = {}

    def append(self, *rows: Mapping[str, float | str | np.ndarray]) -> None:
        """Store one tick: the rows' values by name (a name in a later row overrides the
        same name in an earlier one, as merging the rows into one dict would; the runner's,
        the controller's and the scenario's without the merge); the first tick fixes the
        names, widths and types of the columns."""
        cols = self._cols
        if not cols:
            for key, value in {k: v for row in rows for k, v in row.items()}.items():
                if isinstance(value, str):
                    cols[key] = np.empty(self.capacity, dtype=object)
                else:
                    shape = np.shape(value)
                    cols[key] = np.full((self.capacity, *shape), np.nan)
        i = self.n
        for row in rows:
            for key, value in row.items():
                cols[key][i] = value
        self.n += 1

    @property
    def columns(self) -> dict[str, np.ndarray]:
        """The filled part of every column (views)."""
        return {key: col[: self.n] for key, col in self._cols.items()}

    def flat(self) -> dict[str, np.ndarray]:
        """Columns with vectors split into ``name[j]`` scalar columns."""
        out: dict[str, np.ndarray] = {}
        for key, col in self.columns.items():
            if col.ndim == 2:
                for j in range(col.shape[1]):
                    out[f"{key}[{j}]"] = col[:, j]
            else:
                out[key] = col
        return out

    def save(self, folder: Path, stem: str = "log", fmt: str = "parquet") -> Path:
        """Write the log to ``folder/stem.parquet`` (typed columns) or ``folder/stem.csv``.

        Raises:
            WorkbenchError: an unknown format.
        """
        if fmt not in FORMATS:
            raise WorkbenchError(f"unknown log format {fmt!r}; valid: {', '.join(FORMATS)}")
        folder.mkdir(parents=True, exist_ok=True)
        flat = self.flat()
        if fmt == "parquet":
            import pyarrow.parquet as pq

            path = folder / f"{stem}.parquet"
            table = _table(flat)
            floats = [f.name for f in table.schema if f.type == "double"]
            others = [f.name for f in table.schema if f.type != "double"]
            # floats byte-split before zstd: a 3 s crawl 1.2 MB instead of 1.8 (CSV 4.4)
            pq.write_table(table, path, compression="zstd", use_byte_stream_split=floats,
                           use_dictionary=others)
            return path
        path = folder / f"{stem}.csv"
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(flat)
            writer.writerows(zip(*flat.values(), strict=True))
        return path


def _table(flat: Mapping[str, np.ndarray]) -> pa.Table:
    """The flat columns as a typed pyarrow table."""
    import pyarrow as pa

    arrays = {}
    for key, col in flat.items():
        if col.dtype == object:
            arrays[key] = pa.array(col.astype(str)).dictionary_encode()
        elif key in BOOLEAN and np.isin(col, (0.0, 1.0)).all():
            arrays[key] = pa.array(col != 0)
        elif key in INTEGER and np.isfinite(col).all() and (col == np.round(col)).all():
            arrays[key] = pa.array(col.astype(np.int64))
        else:
            arrays[key] = pa.array(col)
    return pa.table(arrays)


def load(path: Path) -> dict[str, np.ndarray]:
    """Read a saved log back as flat columns (vectors stay split as ``name[j]``)."""
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        return {name: table[name].to_numpy(zero_copy_only=False) for name in table.column_names}
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        values = [r[j] for r in body]
        try:
            out[name] = np.array(values, dtype=float)
        except ValueError:
            out[name] = np.array(values, dtype=object)
    return out


def log_file(folder: Path) -> Path | None:
    """The run's log in ``folder`` (``log.parquet`` or ``log.csv``), None where none."""
    for name in ("log.parquet", "log.csv"):
        if (folder / name).is_file():
            return folder / name
    return None
