"""Byte-reproducible storage: an ``.npz`` of arrays plus a ``.json`` metadata sidecar.

``numpy.savez`` stamps every member with the current time, so the same arrays saved twice give
different bytes. :func:`write_npz` writes the same zip layout (one ``.npy`` member per array,
readable by ``numpy.load``) with a fixed timestamp and sorted members, so equal arrays give
equal files and the sidecar's sha256 identifies the content.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: The zip format's earliest representable time: a constant, so files do not depend on "now".
_FIXED_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def write_npz(path: Path, arrays: Mapping[str, np.ndarray]) -> str:
    """Write ``arrays`` to ``path`` deterministically; return the file's sha256 (hex)."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name in sorted(arrays):
            buffer = io.BytesIO()
            np.lib.format.write_array(
                buffer, np.ascontiguousarray(arrays[name]), allow_pickle=False
            )
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_FIXED_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, buffer.getvalue())
    return sha256_of(path)


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def write_json(path: Path, metadata: Mapping[str, Any]) -> None:
    """Write ``metadata`` as indented, key-sorted JSON (stable bytes)."""
    text = json.dumps(metadata, indent=2, sort_keys=True, allow_nan=False)
    path.write_text(text + "\n", encoding="utf-8")


def read_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}
