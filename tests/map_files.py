"""Read and write the arrays of a saved map file, for the loader tests that craft bad files."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np


def read_map_arrays(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """The header (a dict) and the other arrays of the map file at ``path``."""
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    return json.loads(str(arrays.pop("header"))), arrays


def write_map_arrays(path: Path, header: Any, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``arrays`` with ``header`` (a dict, saved as JSON; any other array as it is; None:
    no header member) to ``path``."""
    h = {} if header is None else {"header": np.array(json.dumps(header)) if isinstance(header, dict) else header}
    np.savez(path, **h, **arrays)
    return path
