"""Tables: dicts of numpy arrays, and pandas DataFrames of them where pandas is installed."""

from __future__ import annotations

import csv
import io
from typing import Dict, Mapping

import numpy as np

Columns = Dict[str, np.ndarray]


def from_native(table) -> Columns:
    """A table of `hddservo._native` (one `(name, dtype, bytearray)` per column) as a dict
    of numpy arrays: each array views its bytearray (no copy) and is writable."""
    return {name: np.frombuffer(buf, dtype=dtype) for name, dtype, buf in table}


def frame(columns: Mapping[str, np.ndarray]):
    """A pandas DataFrame of `columns` (same names, same dtypes); ImportError without pandas."""
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "DataFrames need pandas: pip install pandas (or use the dict of numpy arrays)"
        ) from e
    return pd.DataFrame(dict(columns), copy=False)


def _column(cells: list, integer: bool) -> np.ndarray:
    """One CSV column as its numpy type: bool (every cell true/false), int64 (an
    `integer` column), float64 (a number; an empty cell is NaN) or str."""
    if cells and all(c in ("true", "false") for c in cells):
        return np.array([c == "true" for c in cells], dtype=bool)
    if integer:
        return np.array([int(c) for c in cells], dtype=np.int64)
    try:
        return np.array([float(c) if c != "" else np.nan for c in cells], dtype=np.float64)
    except ValueError:
        return np.array(cells, dtype=object)


def parse_csv(text: str, integers=()) -> Columns:
    """CSV text with a header line (the project's files: cases.csv) as columns: the
    columns named in `integers` as int64, the other numbers as float64 (Rust prints 1.0
    as `1`; floats are its shortest round-trip text, read back to the same bits), an
    empty cell as NaN, true/false as bool, anything else as str."""
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        return {}
    header, body = rows[0], rows[1:]
    return {
        name: _column([r[i] for r in body], name in integers) for i, name in enumerate(header)
    }


def records(rows: list, columns: list) -> Columns:
    """A list of dicts (JSON records) as columns of the given keys; a None is NaN."""
    out: Columns = {}
    for key in columns:
        values = [r.get(key) for r in rows]
        if all(isinstance(v, bool) for v in values):
            out[key] = np.array(values, dtype=bool)
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            out[key] = np.array(values, dtype=np.int64)
        elif all(v is None or isinstance(v, (int, float)) for v in values):
            out[key] = np.array([np.nan if v is None else v for v in values], dtype=np.float64)
        else:
            out[key] = np.array(values, dtype=object)
    return out
