"""Byte offsets of the ``mjData`` fields the compiled callbacks read, checked against MuJoCo.

A MuJoCo callback receives bare ``const mjModel*`` and ``const mjData*`` pointers. To read
``d->act`` or ``d->actuator_length`` from compiled code we need the byte offset of those
pointer fields inside the ``mjData`` struct. They follow from the struct declaration, which
the installed MuJoCo describes in :mod:`mujoco.introspect`, under the C layout rules of the
x86-64/arm64 ABIs (natural alignment, no packing). The offsets are then *verified* on a
probe model against the array addresses the Python bindings report, so a MuJoCo whose
layout we computed wrongly fails loudly at import instead of reading the wrong memory.
"""

from __future__ import annotations

import ctypes
import functools

import mujoco
import numpy as np
from mujoco.introspect import ast_nodes, structs

__all__ = ["DataOffsets", "data_offsets", "UnsupportedMujocoError"]

# sizes (= alignments) of the scalar types that appear in mjModel/mjData
_SCALAR_SIZE = {
    "mjtNum": 8,
    "mjtSize": 8,
    "size_t": 8,
    "uintptr_t": 8,
    "uint64_t": 8,
    "int": 4,
    "float": 4,
    "mjtByte": 1,
    "mjtBool": 1,
    "char": 1,
}


class UnsupportedMujocoError(ImportError):
    """The installed MuJoCo's struct layout could not be determined and verified."""


def _size_align(t) -> tuple[int, int]:
    if isinstance(t, ast_nodes.PointerType):
        return ctypes.sizeof(ctypes.c_void_p), ctypes.alignment(ctypes.c_void_p)
    if isinstance(t, ast_nodes.ArrayType):
        size, align = _size_align(t.inner_type)
        return size * int(np.prod(t.extents)), align
    if isinstance(t, ast_nodes.AnonymousStructDecl):
        offsets, align = _struct_layout(tuple(t.fields))
        return offsets["__size__"], align
    if isinstance(t, ast_nodes.AnonymousUnionDecl):
        parts = [_size_align(f.type) for f in t.fields]
        align = max(a for _, a in parts)
        size = max(s for s, _ in parts)
        return -(-size // align) * align, align
    if t.name in _SCALAR_SIZE:
        return _SCALAR_SIZE[t.name], _SCALAR_SIZE[t.name]
    if t.name in structs.STRUCTS:
        offsets, align = _struct_layout(tuple(structs.STRUCTS[t.name].fields))
        return offsets["__size__"], align
    raise UnsupportedMujocoError(f"unknown type {t.name!r} in the MuJoCo struct declarations")


def _struct_layout(fields) -> tuple[dict[str, int], int]:
    offset, max_align, out = 0, 1, {}
    for f in fields:
        size, align = _size_align(f.type)
        offset = -(-offset // align) * align
        out[f.name] = offset
        offset += size
        max_align = max(max_align, align)
    out["__size__"] = -(-offset // max_align) * max_align
    return out, max_align


class DataOffsets:
    """Byte offsets inside ``mjData`` of the fields the callbacks use.

    Attributes:
        act, act_dot, ctrl, actuator_length, actuator_velocity: offsets of the pointer fields.
        time: offset of the ``mjtNum time`` field.
    """

    FIELDS = ("act", "act_dot", "ctrl", "actuator_length", "actuator_velocity", "time")

    def __init__(self, offsets: dict[str, int]):
        for name in self.FIELDS:
            setattr(self, name, int(offsets[name]))

    def as_tuple(self) -> tuple[int, ...]:
        return tuple(getattr(self, n) for n in self.FIELDS)


_PROBE = """
<mujoco>
  <worldbody>
    <site name="origin"/>
    <body pos="0.1 0 0"><joint name="x" type="slide" axis="1 0 0"/><geom size="0.01" mass="1"/><site name="end"/></body>
  </worldbody>
  <tendon><spatial name="t"><site site="origin"/><site site="end"/></spatial></tendon>
  <actuator>
    <motor joint="x"/>
    <general tendon="t" dyntype="user" gaintype="user" biastype="user" actdim="2"/>
  </actuator>
</mujoco>
"""


@functools.cache
def data_offsets() -> DataOffsets:
    """The verified offsets (computed once per process).

    Raises:
        UnsupportedMujocoError: if a computed offset does not hold the address the Python
            bindings report for that field on a probe model.
    """
    offsets, _ = _struct_layout(tuple(structs.STRUCTS["mjData"].fields))
    model = mujoco.MjModel.from_xml_string(_PROBE)
    data = mujoco.MjData(model)
    base = data._address
    for name in DataOffsets.FIELDS[:-1]:
        stored = ctypes.c_void_p.from_address(base + offsets[name]).value
        expected = getattr(data, name).ctypes.data
        if stored != expected:
            raise UnsupportedMujocoError(
                f"MuJoCo {mujoco.__version__}: the computed offset {offsets[name]} of mjData.{name} does not hold "
                f"that array's address; hillmj's compiled callbacks cannot run with this MuJoCo build"
            )
    data.time = 1234.5678
    if ctypes.c_double.from_address(base + offsets["time"]).value != 1234.5678:
        raise UnsupportedMujocoError(
            f"MuJoCo {mujoco.__version__}: the computed offset {offsets['time']} of mjData.time is wrong"
        )
    return DataOffsets(offsets)
