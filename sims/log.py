"""A run's time series: preallocated named columns, saved as Parquet (pyarrow) or CSV.

A column holds one scalar or one fixed-length vector per tick. On disk each vector
column ``name`` of width k becomes k flat columns ``name[0] .. name[k-1]``, and string
columns (QP status) are kept as text.
"""

from __future__ import annotations

import csv
import importlib.util
from collections.abc import Mapping
from pathlib import Path

import numpy as np

HAS_PYARROW = importlib.util.find_spec("pyarrow") is not None


class Log:
    """Named per-tick columns, allocated on the first row.

    Args:
        capacity: the number of ticks to allocate.
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.n = 0
        self._cols: dict[str, np.ndarray] = {}

    def append(self, row: Mapping[str, float | str | np.ndarray]) -> None:
        """Store one tick; the first row fixes the names, widths and types of the columns."""
        if not self._cols:
            for key, value in row.items():
                if isinstance(value, str):
                    self._cols[key] = np.empty(self.capacity, dtype=object)
                else:
                    shape = np.shape(value)
                    self._cols[key] = np.full((self.capacity, *shape), np.nan)
        i = self.n
        for key, value in row.items():
            self._cols[key][i] = value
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

    def save(self, folder: Path, stem: str = "log") -> Path:
        """Write the log to ``folder/stem.parquet`` if pyarrow is installed, else ``.csv``."""
        folder.mkdir(parents=True, exist_ok=True)
        flat = self.flat()
        if HAS_PYARROW:
            import pyarrow as pa
            import pyarrow.parquet as pq

            path = folder / f"{stem}.parquet"
            table = pa.table(
                {k: (v.astype(str) if v.dtype == object else v) for k, v in flat.items()}
            )
            pq.write_table(table, path)
            return path
        path = folder / f"{stem}.csv"
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(flat)
            writer.writerows(zip(*flat.values(), strict=True))
        return path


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
