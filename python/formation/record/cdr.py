"""CDR of many messages of one type at once, with numpy.

rosbags serialises one message in about 40-90 us here (a Python call per nested field);
a simulated run has tens of thousands of fixed-layout messages (poses, twists, errors),
and that alone would double the time of a diamond run. When every string of a batch is
the same (the frame ids of a channel) and every sequence has the same length, all the
messages share one byte layout: the constants are written once into a template, the
numbers of all the messages are written into a numpy structured array laid over copies
of it, and each row is one message.

The layout follows XCDR1 little endian as rosbags and the ROS 2 middlewares write it: a
4-byte encapsulation header (00 01 00 00), then each primitive aligned to its own size
counted from the end of that header, a string as uint32 length (with the NUL) + bytes +
NUL, a sequence as uint32 count + elements. tests/python/test_record_cdr.py checks the
bytes against rosbags' ``serialize_cdr`` for every type a recording batches.
"""

from __future__ import annotations

import numpy as np

from formation.record.types import typestore

_BASE = {"bool": "u1", "byte": "u1", "char": "u1", "uint8": "u1", "int8": "i1", "uint16": "<u2",
         "int16": "<i2", "uint32": "<u4", "int32": "<i4", "uint64": "<u8", "int64": "<i8",
         "float32": "<f4", "float64": "<f8"}
_HEADER = b"\x00\x01\x00\x00"


class _Layout:
    def __init__(self, strings, lengths):
        self.strings, self.lengths = strings, lengths
        self.pos = 0               # offset after the encapsulation header
        self.const = bytearray()   # the template, without the header
        self.fields = {}           # path -> (dtype, offset, shape)

    def _align(self, n):
        self.pos += -self.pos % n
        self._grow()

    def _grow(self):
        if len(self.const) < self.pos:
            self.const.extend(b"\x00" * (self.pos - len(self.const)))

    def _put(self, data: bytes):
        self._grow()
        self.const[self.pos:self.pos + len(data)] = data
        self.pos += len(data)

    def base(self, path, name):
        if name == "string":
            if path not in self.strings:
                raise ValueError(f"{path}: a batched string needs a constant value")
            raw = self.strings[path].encode() + b"\x00"
            self._align(4)
            self._put(np.uint32(len(raw)).tobytes() + raw)
            return
        dt = np.dtype(_BASE[name])
        self._align(dt.itemsize)
        self.fields[path] = (dt, self.pos, ())
        self.pos += dt.itemsize
        self._grow()

    def node(self, path, node):
        from rosbags.interfaces import Nodetype  # noqa: PLC0415

        kind, info = node
        if kind == Nodetype.BASE:
            self.base(path, info[0])
        elif kind == Nodetype.NAME:
            self.message(path, info)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            sub, count = info
            if kind == Nodetype.SEQUENCE:
                if path not in self.lengths:
                    raise ValueError(f"{path}: a batched sequence needs a constant length")
                count = self.lengths[path]
                self._align(4)
                self._put(np.uint32(count).tobytes())
            if sub[0] == Nodetype.BASE and sub[1][0] != "string":
                dt = np.dtype(_BASE[sub[1][0]])
                if count:
                    self._align(dt.itemsize)
                self.fields[path] = (dt, self.pos, (count,))
                self.pos += dt.itemsize * count
                self._grow()
            else:
                for i in range(count):
                    self.node(f"{path}.{i}", sub)

    def message(self, prefix, typename):
        _, fields = typestore().fielddefs[typename]
        for name, node in fields:
            self.node(f"{prefix}.{name}" if prefix else name, node)


class BatchEncoder:
    """Encodes messages of ``typename`` whose strings (``strings``: path -> text) and
    sequence lengths (``lengths``: path -> count) are the same for every message. Paths
    are dotted field names, sequence elements by index: "header.frame_id",
    "transforms.0.transform.translation.x"."""

    def __init__(self, typename: str, strings: dict | None = None, lengths: dict | None = None):
        lay = _Layout(strings or {}, lengths or {})
        lay.message("", typename)
        self.typename = typename
        self.size = 4 + lay.pos
        self.template = np.frombuffer(_HEADER + bytes(lay.const[:lay.pos]), np.uint8)
        self.fields = lay.fields
        self.dtype = np.dtype({"names": list(lay.fields),
                               "formats": [(dt, shape) if shape else dt for dt, _, shape in lay.fields.values()],
                               "offsets": [4 + off for _, off, _ in lay.fields.values()],
                               "itemsize": self.size})

    def encode(self, n: int, values: dict) -> list[bytes]:
        """``n`` messages; ``values`` maps paths to arrays of n values (or one value for
        all); numbers not given are zero. Returns each message's CDR bytes."""
        buf = np.empty((n, self.size), np.uint8)
        buf[:] = self.template
        rows = buf.view(self.dtype).reshape(n)
        for path, v in values.items():
            if path not in self.fields:
                raise KeyError(f"{self.typename} has no numeric field {path}")
            rows[path] = v
        flat = buf.tobytes()
        s = self.size
        return [flat[i * s:(i + 1) * s] for i in range(n)]


def stamp_fields(prefix: str, t_ns: np.ndarray) -> dict:
    """builtin_interfaces/Time fields at ``prefix`` from times in ns (>= 0)."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    return {f"{prefix}.sec": t_ns // 1_000_000_000, f"{prefix}.nanosec": t_ns % 1_000_000_000}
