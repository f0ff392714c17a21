"""The wire contract's messages as ctypes structures and numpy dtypes.

The structures are the contract's own Python module, `hdd_servo_wire` (generated from
the Rust layouts of crates/wire, `crates/wire/python/hdd_servo_wire.py`; the package
ships it as `hddservo.hdd_servo_wire`). When this module loads, each structure is
checked against the compiled Rust type of this very package (`_native.MESSAGES`: its
type name, size, alignment, and its fields in layout order with their types, read from
the Rust struct itself): a structure that does not match the Rust it was built with is
an ImportError, never a misread byte. `type_name()` is the iceoryx2 type name the
services compare (there is no type hash: the name, the size and the alignment are what
must agree).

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
from . import hdd_servo_wire as wire

#: The ctypes type of each Rust field type.
CTYPES = {
    "u64": ctypes.c_uint64,
    "i64": ctypes.c_int64,
    "u32": ctypes.c_uint32,
    "f64": ctypes.c_double,
}


def check(cls: Type[ctypes.Structure], rust: dict) -> None:
    """Raises ImportError where `cls` differs from the Rust layout `rust` (an entry of
    `_native.MESSAGES`): type name, size, alignment, field names, order and types."""
    name = cls.__name__
    ours = [(f, t) for f, t in cls._fields_]
    theirs = [(f, CTYPES[kind]) for f, kind in rust["fields"]]
    problems = []
    if cls.type_name() != rust["type_name"]:
        problems.append(f"type name {cls.type_name()!r}, Rust's {rust['type_name']!r}")
    if (ctypes.sizeof(cls), ctypes.alignment(cls)) != (rust["size"], rust["align"]):
        problems.append(
            f"{ctypes.sizeof(cls)} bytes aligned to {ctypes.alignment(cls)}, Rust's "
            f"{rust['size']} aligned to {rust['align']}"
        )
    if ours != theirs:
        problems.append(f"fields {ours}, Rust's {theirs}")
    if problems:
        raise ImportError(
            f"hdd_servo_wire.{name} is not the Rust message this package was built with: "
            + "; ".join(problems)
            + " (regenerate crates/wire/python/hdd_servo_wire.py and rebuild)"
        )


#: The ctypes structure of each message, by its Rust name.
STRUCTS: Dict[str, Type[ctypes.Structure]] = {cls.__name__: cls for cls in wire.MESSAGES}
if sorted(STRUCTS) != sorted(_native.MESSAGES):
    raise ImportError(
        f"hdd_servo_wire has the messages {sorted(STRUCTS)}, Rust {sorted(_native.MESSAGES)}"
    )
for _name, _cls in STRUCTS.items():
    check(_cls, _native.MESSAGES[_name])

#: The numpy dtype of each message (the same bytes as its structure).
DTYPES: Dict[str, np.dtype] = {name: np.dtype(s) for name, s in STRUCTS.items()}
#: The message of each topic.
TOPICS: Dict[str, str] = {cls.TOPIC: cls.__name__ for cls in wire.MESSAGES}
