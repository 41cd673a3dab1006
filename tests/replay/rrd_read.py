"""Read an .rrd back with rerun's own API (a local catalog server over the file)."""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import polars as pl


class Rrd:
    def __init__(self, path: Path):
        import rerun as rr

        self._server = rr.server.Server(datasets={"d": [str(path)]})
        self.dataset = self._server.client().get_dataset("d")
        self._tables: dict[str, pl.DataFrame] = {}
        self._columns: dict[str, list[str]] = {}

    def close(self):
        self._server.__exit__(None, None, None)

    def table(self, index: str, entity: str | None = None) -> pl.DataFrame:
        """Every column on ``index`` (or only ``entity``'s: reading one entity takes ~20 ms, all ~2 s)."""
        key = f"{index}|{entity}"
        if key not in self._tables:
            d = self.dataset if entity is None else self.dataset.filter_contents([entity])
            self._tables[key] = d.reader(index=index).to_polars()
        return self._tables[key]

    def columns(self, index: str = "log_time_s") -> list[str]:
        """The reader's column names, from its plan (the same names as a whole read's, without reading)."""
        if index not in self._columns:
            self._columns[index] = self.dataset.reader(index=index).schema().names
        return self._columns[index]

    def entities(self) -> set[str]:
        return {c.split(":")[0] for c in self.columns() if c.startswith("/")}

    def series(self, entity: str, index: str = "log_time_s") -> tuple[np.ndarray, np.ndarray]:
        """(index values, scalar values) of one Scalars entity, in index order."""
        col = f"{entity}:Scalars:scalars"
        t = self.table(index, entity).select(index, col).filter(pl.col(col).is_not_null()).sort(index)
        idx = t[index]
        if idx.dtype == pl.Duration:
            idx = idx.dt.total_nanoseconds() / 1e9
        values = np.array([x[0] if len(x) else np.nan for x in t[col].to_list()], float)
        return idx.to_numpy().astype(float), values

    def static(self) -> dict:
        """Static columns (styles, the summary text document), first row."""
        return self.dataset.reader(index=None).to_polars().row(0, named=True)

    def tensor(self, entity: str) -> np.ndarray:
        """A static Tensor's data, shaped (read through pyarrow: polars has no union type)."""
        t = self.dataset.reader(index=None).to_arrow_table()
        (d,) = t.column(f"{entity}:Tensor:data").to_pylist()[0]
        return np.asarray(d["buffer"], float).reshape(d["shape"])

    def properties(self) -> dict:
        """Recording properties (``property:<name>:<field>``; dots in field names become underscores)."""
        return self.dataset.segment_table().to_polars().row(0, named=True)


def rrd_verify(path: Path) -> subprocess.CompletedProcess:
    import shutil
    import sys

    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    return subprocess.run([exe, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
