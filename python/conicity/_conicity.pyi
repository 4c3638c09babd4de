"""Type stub of the compiled extension ``conicity._conicity``.

Private: call the functions of :mod:`conicity` instead, which normalise the
arguments (paths, mappings, arrays) and document the results. Functions
returning ``str`` return the command's ``--json`` document as JSON text.
"""

from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

_Columns = List[Tuple[str, npt.NDArray[np.float64]]]

def geometry(
    wheel: str, rail: str, inclination: float, gauge: float, back_to_back: float
) -> str: ...
def conicity_function_file(path: str) -> str: ...
def conicity_function_table(
    y_mm: npt.NDArray[np.float64], delta_r_mm: npt.NDArray[np.float64]
) -> str: ...
def simulate(
    scenario: Union[str, Mapping[str, Any]], out: Optional[str] = None
) -> Dict[str, Dict[str, npt.NDArray[np.float64]]]: ...
def estimate(
    measurements: Union[str, _Columns],
    track_geometry: Union[str, _Columns, None],
    config: Union[str, Mapping[str, Any], None],
) -> Tuple[_Columns, Dict[str, Any], Optional[str], List[str]]: ...
def stability(speed_kmh: float, vehicle: Optional[str] = None) -> str: ...
def read_manifest(path: str) -> List[Dict[str, Any]]: ...
def estimate_recording(row: Dict[str, Any], base: str) -> List[Dict[str, Any]]: ...

TREND_COLUMNS: List[str]
MANIFEST_COLUMNS: List[str]
