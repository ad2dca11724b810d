"""CSV logs: one row per 0.1 s sample, header row with t, u, engine_rpm, y (optional v_ref).

Extra columns are ignored. Errors name the file, the line (1 = header) and the column.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from hydrodrive_ros.data.log_table import OPTIONAL, REQUIRED, LogError, LogTable, build_table


def read_columns(path: str | Path, required: Sequence[str], optional: Sequence[str] = ()) -> tuple[
        dict[str, np.ndarray], list[int]]:
    """Read the named numeric columns of a CSV file; returns (columns, line number of each row)."""
    path = Path(path)
    try:
        handle = path.open(newline="")
    except FileNotFoundError as exc:
        raise LogError(f"{path}: file not found") from exc
    except IsADirectoryError as exc:
        raise LogError(f"{path}: is a directory, not a CSV file") from exc
    with handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None:
            raise LogError(f"{path}: empty file (expected a header row with {', '.join(required)})")
        names = [h.strip() for h in header]
        for name in required:
            if name not in names:
                raise LogError(f"{path}: line 1: missing column '{name}' (required: {', '.join(required)})")
        index = {name: names.index(name) for name in (*required, *optional) if name in names}
        values: dict[str, list[float]] = {name: [] for name in index}
        lines: list[int] = []
        for row in reader:
            line = reader.line_num
            if not row or all(not cell.strip() for cell in row):
                continue
            for name, col in index.items():
                if col >= len(row):
                    raise LogError(f"{path}: line {line}: column '{name}': missing value")
                cell = row[col].strip()
                try:
                    values[name].append(float(cell))
                except ValueError as exc:
                    raise LogError(f"{path}: line {line}: column '{name}': {cell!r} is not a number") from exc
            lines.append(line)
    return {name: np.asarray(v, dtype=float) for name, v in values.items()}, lines


def read_log(path: str | Path, *, min_duration: float = 60.0) -> LogTable:
    """Read and validate a CSV log."""
    columns, lines = read_columns(path, REQUIRED, OPTIONAL)
    return build_table(str(path), columns, lines, min_duration=min_duration)


def write_columns(path: str | Path, columns: Mapping[str, np.ndarray], formats: Mapping[str, str]) -> None:
    """Write equal-length columns as CSV with a header, each formatted with ``formats[name]``."""
    names = list(columns)
    rows = zip(*(columns[n] for n in names), strict=True)
    with Path(path).open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(names)
        for row in rows:
            writer.writerow([format(float(v), formats.get(n, ".6g")) for n, v in zip(names, row, strict=True)])


def write_log(path: str | Path, t: np.ndarray, u: np.ndarray, engine_rpm: np.ndarray, y: np.ndarray,
              v_ref: np.ndarray | None = None) -> None:
    """Write a log in the CSV format that :func:`read_log` reads."""
    columns = {"t": t, "u": u, "engine_rpm": engine_rpm, "y": y}
    if v_ref is not None:
        columns["v_ref"] = v_ref
    write_columns(path, columns, {"t": ".3f", "u": ".6f", "engine_rpm": ".2f", "y": ".6f", "v_ref": ".6f"})
