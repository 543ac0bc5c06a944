"""Result files of a tracksim session: per-run trajectory CSVs, the summary table (paper Table 3–5 metrics, eq. 72
mRMS/mSTD as computed by :mod:`tracksim.core.metrics`), JSON, and the aligned summary printed at the end of a CLI run.

This is the only module that writes result files. Every write is atomic: the data goes to a temporary file in the
target directory, which is then renamed over the target (``os.replace``), so an interrupt (Ctrl-C) or crash leaves
either the old file or the complete new one, never half a file.

Layout::

    DIR/runs/<controller>_run<k>.csv    all trajectory columns, one header row, units in the names
    DIR/runs/index.csv                  one row per run: controller, run index, seed, status, reason, ...
    DIR/summary.csv                     one row per controller (SUMMARY_COLUMNS first, extra keys after)
    DIR/trajectories.geojson            a geo-referenced site's driven paths and route, WGS84 lon/lat (RFC 7946)
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import math
import os
import re
import tempfile
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from tracksim.core.trajectory import STANDARD_COLUMNS, RunResult

_UMASK = os.umask(0)
os.umask(_UMASK)

SUMMARY_COLUMNS: tuple[str, ...] = (
    "controller", "runs", "finished",
    "cross_track_mrms_m", "cross_track_mstd_m", "heading_mrms_rad", "heading_mstd_rad",
    "max_abs_cross_track_m", "mean_time_to_finish_s",
)
RUN_INDEX_COLUMNS: tuple[str, ...] = (
    "controller", "run_index", "seed", "status", "reason", "time_to_finish_s", "samples", "file",
)
# Table headers of the printed summary: (name, unit) on two lines, so the table fits about 100 columns; other keys
# are shown as they are.
_PRETTY_HEADERS = {
    "cross_track_mrms_m": ("y_e mRMS", "[m]"),
    "cross_track_mstd_m": ("y_e mSTD", "[m]"),
    "heading_mrms_rad": ("θ_e mRMS", "[rad]"),
    "heading_mstd_rad": ("θ_e mSTD", "[rad]"),
    "max_abs_cross_track_m": ("max|y_e|", "[m]"),
    "mean_time_to_finish_s": ("t_finish", "[s]"),
}


@contextlib.contextmanager
def atomic_output(path: FsPath | str) -> Iterator[FsPath]:
    """Yield a temporary path next to ``path``; on success rename it over ``path``, on any exit by exception
    (including KeyboardInterrupt) delete it and leave ``path`` untouched. Creates the parent directory."""
    target = FsPath(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp = FsPath(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the permissions open() would
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: FsPath | str, text: str) -> FsPath:
    """Write ``text`` (UTF-8) to ``path`` atomically (fsync before the rename)."""
    target = FsPath(path)
    with atomic_output(target) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
    return target


def safe_name(name: str) -> str:
    """``name`` usable as a file name or one Rerun entity-path part: characters other than letters, digits, ``-``
    and ``_`` become ``_`` ("controller" if empty)."""
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name) or "controller"


def run_csv_name(result: RunResult) -> str:
    """File name of one run's CSV: ``<controller>_run<k>.csv`` (:func:`safe_name` of the controller)."""
    return f"{safe_name(result.controller)}_run{result.run_index}.csv"


def _ordered_columns(names: Sequence[str]) -> list[str]:
    """Standard columns in their documented order, then the others (diag_*, ...) in insertion order."""
    standard = [c for c in STANDARD_COLUMNS if c in names]
    return standard + [c for c in names if c not in STANDARD_COLUMNS]


#: Columns of a geo-referenced site's run CSV (after the others): WGS84 latitude/longitude of the true and the
#: measured position, and the true CoM height above the DEM's vertical datum (the sensor measures no height).
GEO_COLUMNS: tuple[str, ...] = ("lat_deg", "lon_deg", "height_m", "meas_lat_deg", "meas_lon_deg")
#: Digits of the geographic columns: 1e-9° is 0.1 mm of latitude.
_GEO_DIGITS = 12


def geo_columns(result: RunResult, site: Any) -> dict[str, np.ndarray]:
    """:data:`GEO_COLUMNS` of a run on the site ``site`` (a ``tracksim.core.geo.SiteFrame``)."""
    traj = result.trajectory
    if len(traj) == 0:
        return {c: np.zeros(0) for c in GEO_COLUMNS}
    lat, lon = site.lat_lon(traj["x_m"], traj["y_m"])
    meas_lat, meas_lon = site.lat_lon(traj["meas_x_m"], traj["meas_y_m"])
    return {"lat_deg": lat, "lon_deg": lon, "height_m": np.asarray(traj["z_m"]) + site.height_offset_m,
            "meas_lat_deg": meas_lat, "meas_lon_deg": meas_lon}


def write_run_csv(directory: FsPath | str, result: RunResult, *, significant_digits: int = 10,
                  site: Any = None) -> FsPath:
    """Write all trajectory columns of one run to ``DIR/runs/<controller>_run<k>.csv``.

    Args:
        directory: Session output directory.
        result: The run; an empty trajectory gives a file with the header row only.
        significant_digits: Digits per value (17 round-trips float64 exactly; 10 keeps files small).
        site: The ``tracksim.core.geo.SiteFrame`` of a geo-referenced site: adds :data:`GEO_COLUMNS`.

    Returns:
        The written file.
    """
    if not 1 <= significant_digits <= 17:
        raise ValueError(f"significant_digits: {significant_digits!r} must be in [1, 17]")
    traj = result.trajectory
    names = _ordered_columns(traj.names)
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    geo = geo_columns(result, site) if site is not None else {}
    if geo:
        buf.seek(0)
        buf.truncate()
        buf.write(",".join(names + list(geo)) + "\n")
    if names and len(traj) > 0:
        table = np.column_stack([np.asarray(traj[c], dtype=np.float64) for c in names])
        fmt = [f"%.{significant_digits}g"] * len(names) + [f"%.{_GEO_DIGITS}g"] * len(geo)
        if geo:
            table = np.column_stack([table, *geo.values()])
        np.savetxt(buf, table, fmt=fmt, delimiter=",")
    return write_text_atomic(FsPath(directory) / "runs" / run_csv_name(result), buf.getvalue())


def read_run_csv(path: FsPath | str) -> dict[str, np.ndarray]:
    """Read a file written by :func:`write_run_csv` back into {column: values}."""
    with open(path, encoding="utf-8") as f:
        header = f.readline().strip()
        names = header.split(",") if header else []
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="loadtxt: input contained no data")
            data = np.loadtxt(f, delimiter=",", ndmin=2, dtype=np.float64)
    if data.size == 0:
        return {n: np.zeros(0) for n in names}
    return {n: data[:, i] for i, n in enumerate(names)}


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float | np.floating):
        return "" if not math.isfinite(value) else repr(float(value))
    if isinstance(value, np.integer):
        return str(int(value))
    if isinstance(value, list | tuple | Mapping):  # an array or table (a sweep axis of poses or regions): as JSON
        return json.dumps(jsonable(value))
    return str(value)


def _write_csv_rows(path: FsPath, header: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> FsPath:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([_cell(row.get(k)) for k in header])
    return write_text_atomic(path, buf.getvalue())


def write_table_csv(path: FsPath | str, header: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> FsPath:
    """Write ``rows`` (dicts) as a CSV with the columns ``header`` (missing keys and non-finite floats: empty)."""
    return _write_csv_rows(FsPath(path), header, rows)


def write_runs_index(directory: FsPath | str, results: Sequence[RunResult]) -> FsPath:
    """Write ``DIR/runs/index.csv``: one row per run (outcome and the name of its trajectory CSV)."""
    rows = [
        {
            "controller": r.controller, "run_index": r.run_index, "seed": r.seed, "status": r.status,
            "reason": r.reason, "time_to_finish_s": r.time_to_finish_s, "samples": len(r.trajectory),
            "file": run_csv_name(r),
        }
        for r in results
    ]
    return _write_csv_rows(FsPath(directory) / "runs" / "index.csv", RUN_INDEX_COLUMNS, rows)


def _summary_header(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    extra: list[str] = []
    for row in rows:
        extra.extend(k for k in row if k not in SUMMARY_COLUMNS and k not in extra)
    return list(SUMMARY_COLUMNS) + extra


def write_summary(directory: FsPath | str, rows: Sequence[Mapping[str, Any]]) -> FsPath:
    """Write ``DIR/summary.csv``: one row per controller; missing values and NaN are empty cells.

    Args:
        directory: Session output directory.
        rows: Metric dicts with (a subset of) :data:`SUMMARY_COLUMNS` keys; extra keys become extra columns.
    """
    return _write_csv_rows(FsPath(directory) / "summary.csv", _summary_header(rows), rows)


def read_summary(path: FsPath | str) -> list[dict[str, str]]:
    """Read a summary CSV back (all values as strings, empty for missing)."""
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def _format_value(key: str, value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            return "–"
        return f"{value:.2f}" if key.endswith("_s") else f"{value:.4f}"
    return str(value)


def format_summary_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The summary as an aligned text table (text left-aligned, numbers right-aligned, units under the headers).

    Missing or non-finite values show as "–". Returns a single line saying so when ``rows`` is empty.
    """
    if not rows:
        return "(no results)"
    keys = [k for k in _summary_header(rows) if any(k in row for row in rows)]
    headers = [_PRETTY_HEADERS.get(k, (k, "")) for k in keys]
    cells = [[_format_value(k, row.get(k)) for k in keys] for row in rows]
    numeric = [all(isinstance(row.get(k), int | float | np.number) or row.get(k) is None for row in rows)
               and k != "controller" for k in keys]
    widths = [max(len(name), len(unit), *(len(c[i]) for c in cells)) for i, (name, unit) in enumerate(headers)]

    def line(values: Sequence[str]) -> str:
        return "  ".join(v.rjust(w) if num else v.ljust(w) for v, w, num in zip(values, widths, numeric, strict=True))

    out = [line([name for name, _ in headers]), line([unit for _, unit in headers]),
           "  ".join("-" * w for w in widths)]
    out.extend(line(c) for c in cells)
    return "\n".join(s.rstrip() for s in out)


def jsonable(obj: Any, fallback: Callable[[Any], Any] | None = None) -> Any:
    """``obj`` as JSON types: numpy scalars and arrays, paths, dataclasses, tuples and sets converted, non-finite
    floats as null. Any other object is returned as it is, or as ``fallback(obj)`` if given (``repr``: metadata that
    must be written whatever it holds)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: jsonable(getattr(obj, f.name), fallback) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v, fallback) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist(), fallback)
    if isinstance(obj, list | tuple | set | frozenset):
        return [jsonable(v, fallback) for v in obj]
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if fallback is None or obj is None or isinstance(obj, bool | int | str):
        return obj
    return fallback(obj)


def write_json(path: FsPath | str, obj: Any, fallback: Callable[[Any], Any] | None = None) -> FsPath:
    """Write ``obj`` as indented, strict JSON (:func:`jsonable`: NaN/inf → null, numpy types converted, other
    objects through ``fallback``) atomically."""
    text = json.dumps(jsonable(obj, fallback), indent=2, ensure_ascii=False, allow_nan=False) + "\n"
    return write_text_atomic(path, text)


def write_table(stem: FsPath | str, columns: Sequence[str], rows: Sequence[Mapping[str, Any]], *,
                parquet: bool = False) -> list[FsPath]:
    """Write a tidy table to ``<stem>.csv`` (missing values and NaN as empty cells) and, with ``parquet``, to
    ``<stem>.parquet`` (pyarrow; NaN kept, missing values null). Both atomically. Returns the files written."""
    target = FsPath(stem)
    written = [_write_csv_rows(target.with_suffix(".csv"), columns, rows)]
    if parquet:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({c: pa.array([_parquet_value(row.get(c)) for row in rows]) for c in columns})
        with atomic_output(target.with_suffix(".parquet")) as tmp:
            pq.write_table(table, tmp)
        written.append(target.with_suffix(".parquet"))
    return written


def _parquet_value(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple | Mapping):  # an axis whose values are arrays or tables: as in the CSV
        return _cell(value)
    return value


def write_trajectories_geojson(directory: FsPath | str, results: Sequence[RunResult], site: Any,
                               route_xy_m: np.ndarray | None = None) -> FsPath:
    """Write ``DIR/trajectories.geojson``: one LineString Feature per run (the true path; properties controller,
    run_index, seed, status) and the route, in WGS84 [lon, lat] (RFC 7946; no heights: GeoJSON's would be above
    the ellipsoid, the DEM's are above its own datum). ``site`` is the ``tracksim.core.geo.SiteFrame``."""
    features = []
    if route_xy_m is not None and len(route_xy_m) >= 2:
        lon, lat = site.from_local(route_xy_m[:, 0], route_xy_m[:, 1])
        features.append({"type": "Feature", "properties": {"role": "route"},
                         "geometry": {"type": "LineString", "coordinates": _lon_lat_pairs(lon, lat)}})
    for r in results:
        if len(r.trajectory) < 2:
            continue
        lon, lat = site.from_local(r.trajectory["x_m"], r.trajectory["y_m"])
        features.append({"type": "Feature",
                         "properties": {"role": "driven", "controller": r.controller, "run_index": r.run_index,
                                        "seed": r.seed, "status": r.status},
                         "geometry": {"type": "LineString", "coordinates": _lon_lat_pairs(lon, lat)}})
    collection = {"type": "FeatureCollection", "features": features}
    return write_text_atomic(FsPath(directory) / "trajectories.geojson", json.dumps(collection) + "\n")


def _lon_lat_pairs(lon: np.ndarray, lat: np.ndarray) -> list[list[float]]:
    return [[round(float(a), 9), round(float(b), 9)] for a, b in zip(lon, lat, strict=True)]


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{_toml_key(str(k))} = {_toml_value(v)}" for k, v in value.items()) + " }" \
            if value else "{}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {type(value).__name__} {value!r}")


def toml_text(data: Mapping[str, Any], header: str = "") -> str:
    """TOML-level ``data`` (tables, arrays, strings, numbers, booleans, as ``tomllib`` reads them) as TOML text:
    ``tomllib.loads(toml_text(d)) == d``. Tables become ``[section]`` headers, arrays of tables inline tables;
    ``header`` lines are written first as comments."""
    out = [f"# {line}".rstrip() for line in header.splitlines()]

    def table(prefix: str, node: Mapping[str, Any]) -> None:
        scalars = [(k, v) for k, v in node.items() if not isinstance(v, Mapping)]
        tables = [(k, v) for k, v in node.items() if isinstance(v, Mapping)]
        if prefix and (scalars or not tables):
            out.append(f"\n[{prefix}]")
        out.extend(f"{_toml_key(str(k))} = {_toml_value(v)}" for k, v in scalars)
        for k, v in tables:
            table(f"{prefix}.{_toml_key(str(k))}" if prefix else _toml_key(str(k)), v)

    table("", data)
    return "\n".join(out).lstrip("\n") + "\n"
