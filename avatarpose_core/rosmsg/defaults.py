"""Build any typestore message with the fields you give and ROS defaults (0, "", empty) for the rest.

rosbags message classes need every field; standard messages carry many a converter does not care
about (a Marker's texture, mesh_file, ...), and their lists differ between distros.
"""

from __future__ import annotations

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from .errors import RosMsgError

_NUMPY = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8, "uint8": np.uint8,
    "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32, "int64": np.int64,
    "uint64": np.uint64, "float32": np.float32, "float64": np.float64,
}


def new_message(store: Typestore, msgtype: str, **fields):
    """An instance of `msgtype` with `fields` set and every other field at its ROS default.

    Raises:
        RosMsgError: unknown type or field name.
    """
    if msgtype not in store.fielddefs:
        raise RosMsgError(f"message type {msgtype!r} is not in the typestore")
    names = [name for name, _ in store.fielddefs[msgtype][1]]
    if unknown := set(fields) - set(names):
        raise RosMsgError(f"{msgtype} has no field {', '.join(sorted(unknown))}")
    values = {name: fields[name] if name in fields else _default(store, desc)
              for name, desc in store.fielddefs[msgtype][1]}
    return store.types[msgtype](**values)


def _default(store: Typestore, desc):
    kind, spec = desc
    if kind == Nodetype.BASE:
        base = spec[0]
        return "" if base == "string" else False if base == "bool" else 0.0 if base.startswith("float") else 0
    if kind == Nodetype.NAME:
        return new_message(store, spec)
    sub, length = spec
    count = length if kind == Nodetype.ARRAY else 0
    if sub[0] == Nodetype.BASE and sub[1][0] in _NUMPY:
        return np.zeros(count, dtype=_NUMPY[sub[1][0]])
    return [_default(store, sub) for _ in range(count)]
