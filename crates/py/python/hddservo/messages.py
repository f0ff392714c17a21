"""The wire contract's messages as ctypes structures and numpy dtypes.

Each structure is made from the compiled Rust types themselves (`_native.MESSAGES`: the
type name with its contract version, the fields in layout order with their types, the
size and the alignment), so it cannot drift from `crates/wire/src/messages.rs`: every
field is `u64`, `i64`, `u32` or `f64`, `#[repr(C)]`, without implicit padding, and the
structure is checked here against Rust's size and alignment when the module loads.
`type_name()` is the iceoryx2 type name the services compare (there is no type hash:
the name, the size and the alignment are what must agree).

- `STRUCTS[name]`: the ctypes structure of message `name` (`PositionSample`,
  `Command`, `ServoTelemetry`, `PlantTruth`, `SeekRequest`);
- `DTYPES[name]`: the numpy dtype of the same bytes (`np.frombuffer(raw, DTYPES[...])`);
- `TOPICS[topic]`: the message that travels on a topic (`sample` → `PositionSample`).
"""

from __future__ import annotations

import ctypes
from typing import Dict, Type

import numpy as np

from . import _native

_CTYPES = {
    "u64": ctypes.c_uint64,
    "i64": ctypes.c_int64,
    "u32": ctypes.c_uint32,
    "f64": ctypes.c_double,
}


def _struct(name: str, layout: dict) -> Type[ctypes.Structure]:
    type_name = layout["type_name"]
    cls = type(
        name,
        (ctypes.Structure,),
        {
            "_fields_": [(f, _CTYPES[kind]) for f, kind in layout["fields"]],
            "type_name": staticmethod(lambda: type_name),
            "__doc__": f"`{type_name}` on topic `{layout['topic']}` (crates/wire/src/messages.rs).",
            "__module__": __name__,
        },
    )
    if ctypes.sizeof(cls) != layout["size"] or ctypes.alignment(cls) != layout["align"]:
        raise ImportError(
            f"{name}: ctypes lays it out in {ctypes.sizeof(cls)} bytes aligned to "
            f"{ctypes.alignment(cls)}, Rust in {layout['size']} aligned to {layout['align']}"
        )
    return cls


#: The ctypes structure of each message, by its Rust name.
STRUCTS: Dict[str, Type[ctypes.Structure]] = {
    name: _struct(name, layout) for name, layout in _native.MESSAGES.items()
}
#: The numpy dtype of each message (the same bytes as its structure).
DTYPES: Dict[str, np.dtype] = {name: np.dtype(s) for name, s in STRUCTS.items()}
#: The message of each topic.
TOPICS: Dict[str, str] = {layout["topic"]: name for name, layout in _native.MESSAGES.items()}

globals().update(STRUCTS)
