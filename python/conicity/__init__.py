"""Wheelset equivalent-conicity estimation from Python.

The ``conicity`` command-line tool as functions, with numpy arrays in and
out (docs/python.md):

- :func:`geometry`: the wheel–rail contact of a profile pair and its EN 15302
  equivalent conicity (``conicity geometry --json``);
- :func:`conicity_function`: the EN 15302 conicity function of a Δr table
  (``conicity geometry --delta-r FILE --json``);
- :func:`simulate`: the truth run of a scenario (``conicity simulate``);
- :func:`estimate`: the conicity estimator on a recording
  (``conicity estimate``), returning :class:`Estimates`;
- :func:`stability`: the critical speed against conicity
  (``conicity stability --json``);
- :func:`read_manifest` and :func:`estimate_recording`: a fleet's manifest
  and the per-recording function ``conicity fleet`` maps over it, for a
  distributed engine (Dask, Ray, Spark; docs/fleet.md).

Errors are :class:`ConicityError` (:class:`InputError`,
:class:`ComputationError`, :class:`FileError`) whose message is exactly the
line the command line prints after ``conicity: error: ``. The notes and
warnings the command prints on stderr are issued as :class:`ConicityWarning`.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Mapping
from typing import Any, Dict, Iterator, List, Optional, Tuple, Union

import numpy as np

from . import _conicity
from ._errors import ComputationError, ConicityError, ConicityWarning, FileError, InputError

__all__ = [
    "ConicityError",
    "InputError",
    "ComputationError",
    "FileError",
    "ConicityWarning",
    "Estimates",
    "geometry",
    "conicity_function",
    "simulate",
    "estimate",
    "stability",
    "read_manifest",
    "estimate_recording",
    "TREND_COLUMNS",
    "MANIFEST_COLUMNS",
]

__version__ = "0.1.0"

PathLike = Union[str, "os.PathLike[str]"]
"""A file path: a ``str`` or an ``os.PathLike`` (``pathlib.Path``)."""

Columns = Mapping[str, Any]
"""Named columns: a mapping of column name to a 1-D array-like of numbers."""


def _is_number(v: object) -> bool:
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))


def _is_scalar(v: object) -> bool:
    return _is_number(v) or isinstance(v, bool)


def _from_json(value: Any) -> Any:
    """A parsed ``--json`` document with its lists as numpy arrays: numbers
    (null: NaN, how the tool writes a value that is not a number) as a
    float64 array, booleans as a bool array, a list of objects whose values
    are all scalars (a table, like the ``curve`` of ``geometry --json``) as
    a dict of column arrays in the first object's key order; dicts keep the
    document's key order."""
    if isinstance(value, dict):
        return {k: _from_json(v) for k, v in value.items()}
    if not isinstance(value, list):
        return value
    if all(_is_number(v) for v in value):
        return np.array([math.nan if v is None else v for v in value], dtype=np.float64)
    if all(isinstance(v, bool) for v in value):
        return np.array(value, dtype=bool)
    if value and all(isinstance(v, dict) for v in value):
        keys = list(value[0])
        if all(list(v) == keys and all(_is_scalar(x) for x in v.values()) for v in value):
            return {k: _from_json([v[k] for v in value]) for k in keys}
    return [_from_json(v) for v in value]


def _document(text: str) -> Dict[str, Any]:
    return _from_json(json.loads(text))


def _is_path(value: object) -> bool:
    return isinstance(value, (str, os.PathLike))


def _is_mapping(value: object) -> bool:
    return isinstance(value, Mapping) or (
        hasattr(value, "keys") and hasattr(value, "__getitem__")
    )


def _columns(value: Any, what: str) -> List[Tuple[str, np.ndarray]]:
    """Named columns as contiguous float64 arrays, in the mapping's order."""
    columns = []
    for key in value.keys():
        if not isinstance(key, str):
            raise InputError(f"{what}: column names must be strings, got {key!r}")
        try:
            array = np.ascontiguousarray(np.asarray(value[key], dtype=np.float64))
        except (TypeError, ValueError) as e:
            raise InputError(f"{what}: field `{key}`: not numbers: {e}") from None
        if array.ndim != 1:
            raise InputError(
                f"{what}: field `{key}`: expected a 1-D array, got shape {array.shape}"
            )
        columns.append((key, array))
    return columns


def _path_or_columns(value: Any, what: str) -> Union[str, List[Tuple[str, np.ndarray]]]:
    if _is_path(value):
        return os.fspath(value)
    if _is_mapping(value):
        return _columns(value, what)
    raise InputError(
        f"{what}: expected a file path or a mapping of column name to array, "
        f"got {type(value).__name__}"
    )


def geometry(
    *,
    wheel: PathLike = "s1002",
    rail: PathLike = "60e1",
    inclination: float = 40.0,
    gauge: float = 1435.0,
    back_to_back: float = 1360.0,
    delta_r: Union[PathLike, Columns, None] = None,
) -> Dict[str, Any]:
    """Contact geometry and EN 15302 equivalent conicity of a wheel and rail
    pair, as ``conicity geometry --json``.

    Args:
        wheel: ``"s1002"`` or a wheel profile file (lateral, vertical in mm).
        rail: ``"60e1"`` or a rail profile file.
        inclination: rail inclination 1:N (``40.0`` is 1:40;
            ``float("inf")`` for vertical rails).
        gauge: track gauge (mm).
        back_to_back: wheelset back-to-back distance (mm).
        delta_r: a Δr table instead of profiles (see
            :func:`conicity_function`); the other arguments must then keep
            their defaults.

    Returns:
        The JSON object of ``conicity geometry --json`` as a dict:
        ``label``, ``wheel``, ``rail``, ``inclination_n`` (absent for
        vertical rails), ``gauge_mm``, ``back_to_back_mm``,
        ``tan_gamma_e_3mm`` and ``np_per_mm_by_method`` (dicts with
        ``harmonic``, ``kinematic``, ``regression``), ``np_per_mm``,
        ``contact_jumps``, and ``curve``: a dict of float64 arrays
        ``amplitude_mm``, ``harmonic``, ``kinematic``, ``regression`` (the
        JSON's list of points as columns).

    Raises:
        InputError: an out-of-range setting (the message names the command
            line's argument, e.g. ``argument `--gauge`: …``) or a malformed
            profile file (file and line).
        FileError: a profile file that cannot be read.
        ComputationError: the contact could not be solved.

    Example:
        >>> import conicity
        >>> g = conicity.geometry(wheel="s1002", rail="60e1", inclination=40)
        >>> round(g["tan_gamma_e_3mm"]["kinematic"], 2)
        0.18
    """
    if delta_r is not None:
        defaults = (wheel, rail, inclination, gauge, back_to_back)
        if defaults != ("s1002", "60e1", 40.0, 1435.0, 1360.0):
            raise InputError(
                "argument `delta_r`: a Δr table is used instead of the profiles; "
                "do not also give wheel, rail, inclination, gauge or back_to_back"
            )
        return conicity_function(delta_r)
    return _document(
        _conicity.geometry(
            os.fspath(wheel), os.fspath(rail), float(inclination), float(gauge), float(back_to_back)
        )
    )


def conicity_function(delta_r_table: Union[PathLike, Columns]) -> Dict[str, Any]:
    """The EN 15302 conicity function of a rolling-radius-difference table,
    as ``conicity geometry --delta-r FILE --json``.

    Args:
        delta_r_table: a ``y_mm,delta_r_mm`` CSV file, or a mapping with
            the arrays ``y_mm`` (strictly increasing lateral displacement,
            mm) and ``delta_r_mm`` (Δr = r_right − r_left, mm).

    Returns:
        A dict: ``label``, ``delta_r_file`` (only for a file),
        ``tan_gamma_e_3mm`` and ``np_per_mm_by_method`` (dicts by method:
        ``harmonic``, ``kinematic``, ``regression``), ``np_per_mm`` (the
        kinematic one), and ``curve``: float64 arrays ``amplitude_mm``
        (0.5, 0.6, … 10 mm, as far as the table reaches), ``harmonic``,
        ``kinematic``, ``regression`` (tanγe by each method).

    Raises:
        InputError: a malformed table (file and line, or the index of the
            point), a mapping without ``y_mm`` or ``delta_r_mm``.
        FileError: the file cannot be read.

    Example:
        >>> import numpy as np, conicity
        >>> y = np.linspace(-10.0, 10.0, 201)
        >>> f = conicity.conicity_function({"y_mm": y, "delta_r_mm": 0.4 * y})
        >>> round(f["tan_gamma_e_3mm"]["kinematic"], 6)   # a cone: Δr = 2λy
        0.2
    """
    if _is_path(delta_r_table):
        return _document(_conicity.conicity_function_file(os.fspath(delta_r_table)))
    if not _is_mapping(delta_r_table):
        raise InputError(
            "delta_r_table: expected a file path or a mapping with `y_mm` and "
            f"`delta_r_mm`, got {type(delta_r_table).__name__}"
        )
    columns = dict(_columns(delta_r_table, "delta_r_table"))
    extra = sorted(set(columns) - {"y_mm", "delta_r_mm"})
    if extra:
        raise InputError(
            f"delta_r_table: unknown key `{extra[0]}` (expected `y_mm` and `delta_r_mm`)"
        )
    for key in ("y_mm", "delta_r_mm"):
        if key not in columns:
            raise InputError(f"delta_r_table: missing key `{key}`")
    return _document(_conicity.conicity_function_table(columns["y_mm"], columns["delta_r_mm"]))


def simulate(
    scenario: Union[PathLike, Mapping[str, Any]], out: Optional[PathLike] = None
) -> Dict[str, Dict[str, np.ndarray]]:
    """Simulates a scenario, as ``conicity simulate SCENARIO --out DIR``.

    Args:
        scenario: a scenario TOML file (file paths in it relative to its
            directory), or a mapping with the file's keys (nested dicts for
            tables, a list of dicts for ``track.segments``; file paths in it
            relative to the current directory). docs/simulator.md lists the
            keys.
        out: also write ``measurements.csv``, ``truth.csv``,
            ``track_geometry_recorded.csv`` and ``vehicle_truth.toml`` into
            this directory (created if needed), as the command does.

    Returns:
        ``{"measurements": …, "truth": …, "track_geometry": …}``, each a
        dict of column name to float64 array with the columns and values of
        the CSV the command writes (``track_geometry`` is
        ``track_geometry_recorded.csv``). A missing sensor sample is NaN
        (an empty field in the CSV).

    Raises:
        InputError: a malformed scenario. The message names the file (or
            ``<scenario dict>`` for a mapping, whose line numbers count in
            its TOML rendering, keys sorted), the line and the dotted key.
        FileError: a file cannot be read or written.
        ComputationError: the simulation failed.

    Example:
        >>> import conicity
        >>> run = conicity.simulate({
        ...     "name": "short", "speed_kmh": 100.0, "duration_s": 0.5,
        ...     "track": {"segments": [{"type": "tangent", "length_m": 100.0}]},
        ...     "contact": {"model": "linear", "conicity": 0.2}})
        >>> run["measurements"]["time_s"].shape
        (501,)
    """
    if _is_path(scenario):
        scenario = os.fspath(scenario)
    elif not isinstance(scenario, Mapping):
        raise InputError(
            f"scenario: expected a file path or a mapping, got {type(scenario).__name__}"
        )
    return _conicity.simulate(scenario, None if out is None else os.fspath(out))


class Estimates(Mapping):
    """The result of :func:`estimate`: a read-only mapping of the estimates
    CSV's column names (in the CSV's order) to float64 arrays, one value per
    measurement row; flag columns (``diverging``, ``conicity_1_held``, …)
    are 0.0 or 1.0.

    Attributes:
        summary: what the run did (the lines ``conicity estimate`` prints):
            ``rows``, ``steps``, ``gap_steps``, ``sample_period_s``,
            ``conicity`` (final estimate of both wheelsets, a float64 array),
            ``diverging_steps``, ``contact`` (``"linear"`` or
            ``"profile"``), ``notes`` (per wheelset a caution or None),
            ``record_offset_m``.
        summary_json: the document ``conicity estimate --summary FILE``
            writes (per wheelset tanγe(3 mm), Np, the conicity function and
            Δr with their standard deviations) as a dict with float64
            arrays, or None.
        messages: the lines ``conicity estimate`` prints on stderr before
            its summary (the track record's offset found, a speed warning),
            in order; :func:`estimate` also issued each as a
            :class:`ConicityWarning`.
    """

    def __init__(
        self,
        columns: List[Tuple[str, np.ndarray]],
        summary: Dict[str, Any],
        summary_json: Optional[Dict[str, Any]],
        messages: Optional[List[str]] = None,
    ) -> None:
        self._columns: Dict[str, np.ndarray] = {}
        for name, values in columns:
            values.flags.writeable = False
            self._columns[name] = values
        self.summary = summary
        self.summary_json = summary_json
        self.messages: List[str] = list(messages or [])

    def __getitem__(self, name: str) -> np.ndarray:
        return self._columns[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)

    def __repr__(self) -> str:
        rows = self.summary.get("rows")
        return f"<conicity.Estimates: {len(self)} columns, {rows} rows>"

    def to_dict(self) -> Dict[str, np.ndarray]:
        """The columns as a plain dict (the same arrays)."""
        return dict(self._columns)

    def to_arrow(self) -> Any:
        """The columns as a ``pyarrow.Table`` (same names and order).

        Raises:
            ImportError: pyarrow is not installed.
        """
        import pyarrow

        return pyarrow.table(self._columns)


def estimate(
    measurements: Union[PathLike, Columns],
    track_geometry: Union[PathLike, Columns, None] = None,
    config: Union[PathLike, Mapping[str, Any], None] = None,
) -> Estimates:
    """Runs the conicity estimator on a recording, as ``conicity estimate
    --measurements M [--track-geometry T] [--config C] --out FILE.csv
    [--summary FILE.json]``. The GIL is released while the filter runs.

    Args:
        measurements: the measurement file (CSV, or Parquet by the
            ``.parquet`` extension, as the command), or a mapping of its column names
            to 1-D arrays (``time_s``, ``accel_wheelset1_mps2``,
            ``accel_wheelset2_mps2``, ``gyro_bogie_radps``,
            ``accel_bogie_mps2``, optionally ``distance_m``, ``speed_mps``;
            NaN in a sensor column is a missing sample, like an empty CSV
            field).
        track_geometry: the track-geometry file or such a mapping
            (``distance_m``, ``alignment_m``, optionally
            ``curvature_per_m``, ``cant_rad``).
        config: the configuration TOML file, or a mapping with its keys
            (docs/user-guide.md, "Configuration").

    Returns:
        :class:`Estimates`: ``keys()`` are the estimates CSV's columns, in
        order; ``.summary`` and ``.summary_json`` the run's summaries;
        ``.messages`` the notes the command prints on stderr;
        ``.to_arrow()`` a ``pyarrow.Table``.

    Warns:
        ConicityWarning: each of those notes (``estimate: the track record
            is offset by …``, ``estimate: warning: the recording's speed
            ranges over …``), with the command's text; silence them with
            ``warnings.simplefilter("ignore", conicity.ConicityWarning)``.

    Raises:
        InputError: bad input, with the command line's message: the file
            (for a mapping: ``<measurements>`` or ``<track_geometry>``; a
            config mapping: ``<config dict>``), the CSV line (row index + 2
            for a mapping) and the field.
        FileError: a file cannot be read.
        ComputationError: a filter step failed (the line where).
    """
    m = _path_or_columns(measurements, "measurements")
    t = None if track_geometry is None else _path_or_columns(track_geometry, "track_geometry")
    if config is None or _is_path(config):
        c: Any = None if config is None else os.fspath(config)
    elif isinstance(config, Mapping):
        c = config
    else:
        raise InputError(
            f"config: expected a file path or a mapping, got {type(config).__name__}"
        )
    columns, summary, summary_json, messages = _conicity.estimate(m, t, c)
    for message in messages:
        warnings.warn(message, ConicityWarning, stacklevel=2)
    return Estimates(
        columns, summary, None if summary_json is None else _document(summary_json), messages
    )


def stability(speed_kmh: float = 250.0, vehicle: Optional[PathLike] = None) -> Dict[str, Any]:
    """Critical (hunting) speed of the half vehicle against equivalent
    conicity, as ``conicity stability --speed SPEED [--vehicle FILE] --json``.

    Args:
        speed_kmh: the operating speed (km/h) to check each conicity
            against.
        vehicle: a vehicle parameter TOML file (docs/vehicle.md); default
            the design vehicle.

    Returns:
        A dict: ``speed_kmh``, ``vehicle``, ``search_max_kmh`` and
        ``critical_speed_kmh``, a dict of arrays ``conicity`` (0.025 …
        0.5), ``critical_speed_kmh`` (float64, NaN where stable up to
        ``search_max_kmh``; null in the JSON) and ``stable_at_speed``
        (bool).

    Raises:
        InputError: a speed out of range (``argument `--speed`: …``), a
            malformed vehicle file.
        FileError: the vehicle file cannot be read.
        ComputationError: an eigenvalue search failed.

    Example:
        >>> import conicity
        >>> s = conicity.stability(250)
        >>> bool(s["critical_speed_kmh"]["stable_at_speed"][0])
        True
    """
    return _document(
        _conicity.stability(float(speed_kmh), None if vehicle is None else os.fspath(vehicle))
    )


MANIFEST_COLUMNS: Tuple[str, ...] = tuple(_conicity.MANIFEST_COLUMNS)
"""The columns of a fleet manifest, the keys of a :func:`read_manifest` row
(which also has ``line``)."""

TREND_COLUMNS: Tuple[str, ...] = tuple(_conicity.TREND_COLUMNS)
"""The columns of the fleet's trend table (``trend.csv`` of ``conicity
fleet``), the keys of an :func:`estimate_recording` row, in order."""


def read_manifest(path: PathLike) -> List[Dict[str, Any]]:
    """Reads and checks a fleet manifest, as ``conicity fleet`` does.

    Args:
        path: the manifest, a CSV or Parquet table (by the extension) with
            the columns ``recording, track_geometry, vehicle, bogie, date,
            config`` (docs/fleet.md); its paths are relative to its folder.

    Returns:
        One dict per recording, in the manifest's order: the six columns
        as ``str`` (``track_geometry`` and ``config`` may be ``""``), then
        ``line``, the manifest line (``int``; a Parquet row counts as the
        CSV line it would be on). Each dict is what
        :func:`estimate_recording` takes.

    Raises:
        InputError: a missing column, an empty recording, vehicle or bogie,
            a date that is not ``YYYY-MM-DD``, a recording listed twice, no
            rows (the file, line and column).
        FileError: the manifest cannot be read.
    """
    return _conicity.read_manifest(os.fspath(path))


def estimate_recording(row: Mapping[str, Any], base: PathLike) -> List[Dict[str, Any]]:
    """One recording of a fleet estimated into its two trend rows: the very
    function ``conicity fleet`` maps over the manifest
    (``conicity::fleet::estimate_recording``), for a distributed engine to
    map over the rows of :func:`read_manifest` (docs/fleet.md, "Beyond one
    machine"). The GIL is released while it runs; it runs on a thread of its
    own with the stack ``conicity fleet`` gives its workers.

    Args:
        row: a manifest row: a mapping with the ``str`` keys of
            :data:`MANIFEST_COLUMNS` (``track_geometry`` and ``config`` may
            be ``""`` or ``None``: none, the defaults) and optionally
            ``line`` (``int``); other keys are ignored.
        base: the folder the row's paths are relative to: the manifest's
            folder (an absolute path, when the workers run elsewhere).

    Returns:
        Two dicts (wheelset 1, leading, then 2, trailing) with the keys of
        :data:`TREND_COLUMNS` in order: ``vehicle``, ``bogie``, ``date``,
        ``recording`` (``str``, from the row), ``wheelset`` (``int``),
        ``conicity``, ``conicity_std``, ``np_per_mm``, ``converged_s``,
        ``nis_flagged_fraction`` (``float``, or ``None`` where
        ``trend.csv`` has an empty field) and ``error`` (``None``, or why
        the recording failed). The values are exactly those of
        ``conicity fleet``'s trend table.

    Raises:
        InputError: a row that is not a manifest row: not a mapping, a
            missing key, a value that is not a ``str``, an empty
            recording, vehicle or bogie, a date that is not
            ``YYYY-MM-DD``. A recording that cannot be estimated (a missing
            file, a bad value, a filter that fails) does not raise: its
            rows carry the message in ``error`` and no values.
    """
    if isinstance(row, Mapping) and not isinstance(row, dict):
        row = dict(row)
    if not _is_path(base):
        raise InputError(f"base: expected a folder path, got {type(base).__name__}")
    return _conicity.estimate_recording(row, os.fspath(base))
