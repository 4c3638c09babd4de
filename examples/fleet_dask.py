"""A fleet's trend table from Dask (docs/fleet.md, "Beyond one machine").

The per-recording function of ``conicity fleet``,
:func:`conicity.estimate_recording`, submitted once per manifest row to a
``dask.distributed`` cluster; the rows gathered in manifest order (wheelset
1 then 2 per recording) into ``OUT/trend.csv`` with the columns and number
formatting of ``conicity fleet``, and ``OUT/trend.parquet`` with its schema
when pyarrow is installed. The table equals ``conicity fleet``'s
(python/tests/test_fleet_dask.py checks it)::

    conicity simulate-fleet scenarios/fleet-tiny.toml --out fleet
    python examples/fleet_dask.py fleet/manifest.csv --out fleet-dask
    conicity fleet fleet/manifest.csv --out fleet-cli   # the same trend.csv

Without ``--scheduler`` it starts a ``LocalCluster`` of ``--workers``
processes (default 2) of one thread each and shuts it down at the end; with
``--scheduler tcp://HOST:8786`` it uses that cluster, whose workers must
have the ``conicity`` package installed and reach the recordings under the
manifest's folder by the same absolute path.

Needs ``dask[distributed]`` (``pip install "dask[distributed]"``).
Unlike ``conicity fleet`` it keeps no per-recording records (no resuming)
and draws no figures.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time
from decimal import Decimal
from pathlib import Path
from typing import Any, Dict, List, Optional

import conicity

# The trend table's text columns (the rest are numbers, `wheelset` an int).
TEXT_COLUMNS = ("vehicle", "bogie", "date", "recording", "error")


def rust_float(v: Optional[float]) -> str:
    """``v`` as the Rust side writes it (``format!("{v}")``, NaN and None
    empty): the shortest digits that read back as ``v``, never an exponent
    (``1e-05`` is ``0.00001``), no ``.0`` on a whole number (``3``).

    Python's ``repr`` gives the same shortest digits except when the exact
    binary value lies half-way between two shortest candidates: ``repr``
    then rounds to even, Rust away from zero
    (``-233891771783429.625`` is ``-233891771783429.62`` in Python,
    ``-233891771783429.63`` in Rust). That case is handled below; on 500 000
    random doubles this function and Rust agree on every one.
    """
    if v is None or math.isnan(v):
        return ""
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    shortest = Decimal(repr(v))
    exact = Decimal(v)  # exact: a double is a finite binary fraction
    if shortest != exact:
        unit = Decimal((0, (1,), shortest.as_tuple().exponent))
        if abs(exact - shortest) * 2 == unit:
            other = shortest + unit if exact > shortest else shortest - unit
            if float(other) == v and abs(other) > abs(shortest):
                shortest = other
    text = format(shortest, "f")
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return text


def trend_rows(manifest: os.PathLike, client: Any) -> List[Dict[str, Any]]:
    """The fleet's trend rows, computed on the Dask ``client``'s workers: one
    task per manifest row, gathered in manifest order."""
    rows = conicity.read_manifest(manifest)
    # Absolute, so that a worker started elsewhere finds the recordings.
    base = str(Path(manifest).resolve().parent)
    futures = client.map(conicity.estimate_recording, rows, base=base, pure=False)
    trend: List[Dict[str, Any]] = []
    for rows_of_recording in client.gather(futures):
        trend.extend(rows_of_recording)
    return trend


def write_csv(path: Path, trend: List[Dict[str, Any]]) -> None:
    """``trend.csv`` as ``conicity fleet`` writes it."""
    tmp = path.with_name(path.name + ".partial")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(conicity.TREND_COLUMNS)
        for r in trend:
            w.writerow(
                [
                    (r[c] or "")
                    if c in TEXT_COLUMNS
                    else str(r[c])
                    if c == "wheelset"
                    else rust_float(r[c])
                    for c in conicity.TREND_COLUMNS
                ]
            )
    os.replace(tmp, path)


def write_parquet(path: Path, trend: List[Dict[str, Any]]) -> None:
    """``trend.parquet`` with the schema of ``conicity fleet``'s: text
    columns non-null utf8 (``error`` empty when none), ``wheelset``
    non-null int64, the numbers nullable float64."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    fields = []
    for c in conicity.TREND_COLUMNS:
        if c in TEXT_COLUMNS:
            fields.append(pa.field(c, pa.string(), nullable=False))
        elif c == "wheelset":
            fields.append(pa.field(c, pa.int64(), nullable=False))
        else:
            fields.append(pa.field(c, pa.float64()))
    schema = pa.schema(fields)
    columns = {
        c: [(r[c] or "") if c in TEXT_COLUMNS else r[c] for r in trend]
        for c in conicity.TREND_COLUMNS
    }
    tmp = path.with_name(path.name + ".partial")
    pq.write_table(pa.table(columns, schema=schema), tmp)
    os.replace(tmp, path)


def write_outputs(out: Path, trend: List[Dict[str, Any]], parquet: bool = True) -> List[Path]:
    """``OUT/trend.csv`` and, with pyarrow and ``parquet``,
    ``OUT/trend.parquet``; returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "trend.csv"]
    write_csv(written[0], trend)
    if parquet:
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            print("fleet_dask: pyarrow not installed; no trend.parquet", file=sys.stderr)
        else:
            written.append(out / "trend.parquet")
            write_parquet(written[1], trend)
    return written


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("manifest", type=Path, help="the fleet manifest (CSV or Parquet)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--scheduler", help="a running Dask scheduler's address (default: a LocalCluster)"
    )
    parser.add_argument(
        "--workers", type=int, default=2, help="LocalCluster worker processes (default 2)"
    )
    parser.add_argument("--no-parquet", action="store_true", help="write trend.csv only")
    args = parser.parse_args(argv)

    from dask.distributed import Client, LocalCluster

    started = time.perf_counter()
    try:
        if args.scheduler:
            with Client(args.scheduler) as client:
                trend = trend_rows(args.manifest, client)
        else:
            with LocalCluster(
                n_workers=args.workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            ) as cluster, Client(cluster) as client:
                trend = trend_rows(args.manifest, client)
    except conicity.ConicityError as e:
        print(f"fleet_dask: error: {e}", file=sys.stderr)
        return e.exit_code
    written = write_outputs(args.out, trend, parquet=not args.no_parquet)
    failed = sum(1 for r in trend[::2] if r["error"] is not None)
    print(
        f"fleet_dask: {len(trend) // 2} recordings ({failed} failed) in "
        f"{time.perf_counter() - started:.1f} s into {', '.join(map(str, written))}",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
