"""The fleet from Dask (issue 18, "Beyond one machine"): examples/fleet_dask.py
on a LocalCluster of 2 worker processes gives the trend table of
`conicity fleet` on the same manifest: the same rows in the same order,
strings equal, floats bit-identical (the same Rust function on the same
inputs), empty values None. Also read_manifest against the manifest CSV,
and the row checks of estimate_recording."""

from __future__ import annotations

import csv
import importlib.util
import os
import time
from pathlib import Path

import pytest

import conicity

from conftest import REPO

# A recording the manifest lists but that does not exist: its rows carry
# the error, in both tables.
MISSING_ROW = "recordings/missing.csv,,V01,1,2026-02-16,\n"


def require(module: str):
    """`module`, which tests/python.rs installs (CONICITY_REQUIRE_DASK=1);
    elsewhere the test is skipped without it."""
    if os.environ.get("CONICITY_REQUIRE_DASK") == "1":
        return importlib.import_module(module)
    return pytest.importorskip(module)


@pytest.fixture(scope="module")
def example():
    """examples/fleet_dask.py as a module."""
    path = REPO / "examples" / "fleet_dask.py"
    spec = importlib.util.spec_from_file_location("fleet_dask", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def fleet(cli, tmp_path_factory) -> Path:
    """The tiny fleet (6 recordings × 5 s) by `conicity simulate-fleet`,
    plus one missing recording; the manifest's absolute path."""
    out = tmp_path_factory.mktemp("fleet")
    cli.ok("simulate-fleet", REPO / "scenarios" / "fleet-tiny.toml", "--out", out)
    manifest = out / "manifest.csv"
    with open(manifest, "a") as f:
        f.write(MISSING_ROW)
    return manifest.resolve()


@pytest.fixture(scope="module")
def cli_out(cli, fleet, tmp_path_factory) -> Path:
    """`conicity fleet` of the manifest."""
    out = tmp_path_factory.mktemp("cli-fleet")
    cli.ok("fleet", fleet, "--out", out)
    return out


def read_trend_csv(path: Path) -> list:
    """A trend.csv as dicts of estimate_recording's types: floats parsed
    with float() (Rust's shortest round-trip text reads back as the same
    double), wheelset int, empty fields None."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == conicity.TREND_COLUMNS
        rows = []
        for r in reader:
            row = {}
            for c in conicity.TREND_COLUMNS:
                v = r[c]
                if c in ("vehicle", "bogie", "date", "recording", "error"):
                    row[c] = v or None
                elif c == "wheelset":
                    row[c] = int(v)
                else:
                    row[c] = float(v) if v != "" else None
            rows.append(row)
    return rows


def assert_same_trend(got: list, expected: list) -> None:
    assert len(got) == len(expected)
    for i, (g, e) in enumerate(zip(got, expected)):
        assert tuple(g) == conicity.TREND_COLUMNS, i
        for c in conicity.TREND_COLUMNS:
            # Exact: == on floats, and the same type (a float is not None).
            assert type(g[c]) is type(e[c]), (i, c, g[c], e[c])
            assert g[c] == e[c], (i, c, g[c], e[c])


@pytest.fixture(scope="module")
def dask_run(example, fleet, tmp_path_factory):
    """The example's trend rows on a LocalCluster of 2 single-thread worker
    processes, its outputs, and the wall time."""
    distributed = require("dask.distributed")
    started = time.perf_counter()
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        pids = client.run(os.getpid)
        trend = example.trend_rows(fleet, client)
    elapsed = time.perf_counter() - started
    print(f"Dask: {len(trend)} trend rows on 2 worker processes in {elapsed:.1f} s")
    out = tmp_path_factory.mktemp("dask-fleet")
    written = example.write_outputs(out, trend)
    return trend, pids, out, written


def test_the_dask_trend_is_the_cli_trend(dask_run, cli_out, fleet):
    trend, pids, _, _ = dask_run
    # Two worker processes, neither of them this one.
    assert len(pids) == 2
    assert len(set(pids.values())) == 2 and os.getpid() not in pids.values()
    expected = read_trend_csv(cli_out / "trend.csv")
    # 7 recordings, wheelset 1 then 2 each, in manifest order.
    manifest = conicity.read_manifest(fleet)
    assert [(r["recording"], r["wheelset"]) for r in expected] == [
        (m["recording"], w) for m in manifest for w in (1, 2)
    ]
    # What the fleet holds: values, an undetermined conicity (empty in the
    # CSV), and the missing recording's error.
    assert sum(r["conicity"] is not None for r in expected) >= 10
    assert expected[-1]["error"] and "missing.csv" in expected[-1]["error"]
    assert expected[-1]["conicity"] is None and expected[0]["error"] is None
    assert_same_trend(trend, expected)


def test_the_examples_files_are_the_clis(dask_run, cli_out):
    _, _, out, written = dask_run
    # The CSV text too: the example writes numbers as Rust does.
    assert (out / "trend.csv").read_text() == (cli_out / "trend.csv").read_text()
    if os.environ.get("CONICITY_REQUIRE_PYARROW") == "1":
        import pyarrow.parquet as pq
    else:
        pq = pytest.importorskip("pyarrow.parquet")
    assert out / "trend.parquet" in written
    got, expected = pq.read_table(out / "trend.parquet"), pq.read_table(cli_out / "trend.parquet")
    assert got.schema == expected.schema
    assert got.equals(expected)


def test_estimate_recording_in_process_is_the_cli_row(fleet, cli_out):
    expected = read_trend_csv(cli_out / "trend.csv")
    rows = conicity.read_manifest(fleet)
    # A path-like base and a relative one from the manifest's folder.
    assert_same_trend(conicity.estimate_recording(rows[1], fleet.parent), expected[2:4])
    here = os.getcwd()
    try:
        os.chdir(fleet.parent)
        assert_same_trend(conicity.estimate_recording(rows[0], "."), expected[0:2])
    finally:
        os.chdir(here)


def test_read_manifest_is_the_manifest(fleet):
    with open(fleet, newline="") as f:
        expected = [dict(r, line=i + 2) for i, r in enumerate(csv.DictReader(f))]
    got = conicity.read_manifest(fleet)
    assert got == expected
    assert [tuple(r) for r in got] == [conicity.MANIFEST_COLUMNS + ("line",)] * len(expected)
    assert len(got) == 7 and got[0]["config"] == "fleet_config.toml"
    assert got[-1]["track_geometry"] == ""


def test_a_parquet_manifest_reads_as_the_csv(fleet, tmp_path):
    if os.environ.get("CONICITY_REQUIRE_PYARROW") == "1":
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq
    else:
        pacsv = pytest.importorskip("pyarrow.csv")
        import pyarrow.parquet as pq
    table = pacsv.read_csv(
        fleet, convert_options=pacsv.ConvertOptions(strings_can_be_null=False,
                                                    column_types={c: "string" for c in conicity.MANIFEST_COLUMNS})
    )
    pq.write_table(table, tmp_path / "manifest.parquet")
    assert conicity.read_manifest(tmp_path / "manifest.parquet") == conicity.read_manifest(fleet)


def test_a_bad_manifest_is_located(cli, tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("recording,track_geometry,vehicle,bogie,date,config\nr.csv,,v,b,2026-02-30,\n")
    code, message = cli.error("fleet", path, "--out", tmp_path / "out")
    with pytest.raises(conicity.InputError) as e:
        conicity.read_manifest(path)
    assert str(e.value) == message
    assert "m.csv:2: field `date`" in message
    with pytest.raises(conicity.FileError):
        conicity.read_manifest(tmp_path / "nowhere.csv")


GOOD_ROW = {
    "recording": "r.csv",
    "track_geometry": "",
    "vehicle": "V01",
    "bogie": "1",
    "date": "2026-01-05",
    "config": "",
}


@pytest.mark.parametrize(
    "change, message",
    [
        ({"vehicle": None}, "row: missing key `vehicle`"),
        ({"date": 20260105}, "row: key `date`: expected a str, got int"),
        ({"recording": b"r.csv"}, "row: key `recording`: expected a str, got bytes"),
        ({"recording": ""}, "row: key `recording`: empty; a value is required"),
        ({"date": "2026-02-30"}, "row: key `date`: `2026-02-30` is not a date YYYY-MM-DD"),
        ({"line": "2"}, "row: key `line`: expected an int, got str"),
        ({"line": -1}, "row: key `line`: not a line number: -1"),
    ],
)
def test_a_bad_row_is_an_input_error(tmp_path, change, message):
    row = {k: v for k, v in {**GOOD_ROW, **change}.items() if v is not None}
    with pytest.raises(conicity.InputError) as e:
        conicity.estimate_recording(row, tmp_path)
    assert str(e.value).startswith(message), str(e.value)


def test_not_a_row(tmp_path):
    with pytest.raises(conicity.InputError, match="row: expected a dict"):
        conicity.estimate_recording(["r.csv"], tmp_path)
    with pytest.raises(conicity.InputError, match="base: expected a folder path"):
        conicity.estimate_recording(GOOD_ROW, None)


def test_a_bad_recording_is_not_an_exception(tmp_path):
    # None for the optional paths, as an engine's reader gives an empty field.
    rows = conicity.estimate_recording({**GOOD_ROW, "config": None, "extra": 1}, tmp_path)
    assert [r["wheelset"] for r in rows] == [1, 2]
    for r in rows:
        assert r["error"] == f"{tmp_path / 'r.csv'}: No such file or directory (os error 2)"
        assert all(r[c] is None for c in conicity.TREND_COLUMNS[5:10])
        assert (r["vehicle"], r["bogie"], r["date"], r["recording"]) == ("V01", "1", "2026-01-05", "r.csv")
