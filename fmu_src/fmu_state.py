"""The byte format of a rockiso FMU state (fmi2GetFMUstate, fmi2SerializeFMUstate), version 1.

An FMU state is a handful of named plain numbers: the declared variables, the FMI state machine's
state and the slave's dynamic state (see ``RockisoSlave.dynamic_state``). They are written and read
here with :mod:`struct`, never pickled or evaluated, so bytes from elsewhere can at worst be
refused. The layout, little-endian::

    magic     8 bytes              b"RKSTATE\\0"
    version   u16                  FORMAT_VERSION
    model     u8 n, n bytes ASCII  the model identifier
    guid      u8 n, n bytes ASCII  the FMU's GUID: another build is another model
    length    u32                  the payload's length in bytes
    payload   u16 count, then per entry: u8 n, n bytes ASCII name, one type byte and the value:
              b"d" float64 | b"q" int64 | b"?" one byte, 0 or 1 | b"D" u32 count, count float64 |
              b"s" u32 n, n bytes UTF-8 (a String parameter; added in version 1, old states read)
    crc32     u32                  zlib.crc32 of everything before it

The native loader checks the envelope (magic to crc32) when bytes are deserialized
(``check_envelope`` in native_state.c); :func:`decode` checks all of it, and that the entries are
exactly those the instance itself would write (names, types, array lengths).
"""
from __future__ import annotations

import struct
import zlib
from typing import Mapping, Union

MAGIC = b"RKSTATE\0"
FORMAT_VERSION = 1
#: What a state entry may hold: a float, an int, a bool, a tuple of floats, or a text (a String
#: parameter: UTF-8, its byte length first).
StateValue = Union[float, int, bool, tuple, str]


class StateFormatError(ValueError):
    """Bytes that are not a state of this FMU (reported without a traceback)."""


def _type_of(value) -> bytes:
    if isinstance(value, bool):
        return b"?"
    if isinstance(value, int):
        return b"q"
    if isinstance(value, float):
        return b"d"
    if isinstance(value, (tuple, list)) and all(isinstance(v, float) for v in value):
        return b"D"
    if isinstance(value, str):
        return b"s"
    raise TypeError(f"a state value must be a float, an int, a bool, a tuple of floats or a text, not "
                    f"{type(value).__name__}: {value!r}")


def _ascii(text: str, what: str) -> bytes:
    data = text.encode("ascii")
    if len(data) > 255:
        raise ValueError(f"{what} {text!r} is longer than 255 bytes")
    return bytes([len(data)]) + data


def encode(model: str, guid: str, values: Mapping[str, StateValue]) -> bytes:
    """The bytes of a state: ``values`` by name, for the FMU ``model`` with GUID ``guid``."""
    payload = [struct.pack("<H", len(values))]
    for name, value in values.items():
        kind = _type_of(value)
        payload.append(_ascii(name, "state entry") + kind)
        if kind == b"d":
            payload.append(struct.pack("<d", value))
        elif kind == b"q":
            payload.append(struct.pack("<q", value))
        elif kind == b"?":
            payload.append(b"\1" if value else b"\0")
        elif kind == b"s":
            text = value.encode("utf-8")
            payload.append(struct.pack("<I", len(text)) + text)
        else:
            payload.append(struct.pack(f"<I{len(value)}d", len(value), *value))
    body = b"".join(payload)
    head = (MAGIC + struct.pack("<H", FORMAT_VERSION) + _ascii(model, "model") + _ascii(guid, "guid")
            + struct.pack("<I", len(body)))
    data = head + body
    return data + struct.pack("<I", zlib.crc32(data))


class _Reader:
    def __init__(self, data: bytes, start: int, end: int):
        self.data, self.at, self.end = data, start, end

    def take(self, n: int, what: str) -> bytes:
        if n < 0 or self.at + n > self.end:
            raise StateFormatError(f"the state bytes are truncated (in {what})")
        chunk = self.data[self.at:self.at + n]
        self.at += n
        return chunk

    def unpack(self, fmt: str, what: str):
        return struct.unpack(fmt, self.take(struct.calcsize(fmt), what))

    def text(self, what: str) -> str:
        raw = self.take(self.unpack("<B", what)[0], what)
        try:
            return raw.decode("ascii")
        except UnicodeDecodeError:
            raise StateFormatError(f"the state's {what} is not ASCII text") from None


def decode(data: bytes, model: str, guid: str,
           like: Mapping[str, StateValue] | None = None) -> dict[str, StateValue]:
    """The values of state bytes written by :func:`encode` for ``model`` and ``guid``.

    With ``like`` (what the instance would write now), the entries must have the same names, types
    and array lengths. Raises :class:`StateFormatError` naming what is wrong.
    """
    data = bytes(data)
    if not data.startswith(MAGIC):
        raise StateFormatError("the bytes are not a rockiso FMU state (no RKSTATE header)")
    head = _Reader(data, len(MAGIC), len(data))
    version = head.unpack("<H", "the header")[0]
    if version != FORMAT_VERSION:
        raise StateFormatError(f"the bytes are a rockiso state of format version {version}; this "
                               f"FMU reads version {FORMAT_VERSION}")
    their_model = head.text("the header")
    if their_model != model:
        raise StateFormatError(f"the bytes are a state of FMU {their_model}, not of {model}")
    their_guid = head.text("the header")
    if their_guid != guid:
        raise StateFormatError(f"the bytes are a state of another build of {model} (GUID "
                               f"{their_guid}; this one is {guid})")
    length = head.unpack("<I", "the header")[0]
    if head.at + length + 4 != len(data):
        raise StateFormatError(f"the state bytes are {len(data)} bytes, the header announces "
                               f"{head.at + length + 4}")
    if zlib.crc32(data[:-4]) != struct.unpack("<I", data[-4:])[0]:
        raise StateFormatError("the state's CRC-32 does not match: the bytes were altered or damaged")
    body = _Reader(data, head.at, head.at + length)
    values: dict[str, StateValue] = {}
    for _ in range(body.unpack("<H", "the payload")[0]):
        name = body.text("an entry name")
        if name in values:
            raise StateFormatError(f"the state holds {name!r} twice")
        kind = body.take(1, name)
        if kind == b"d":
            values[name] = body.unpack("<d", name)[0]
        elif kind == b"q":
            values[name] = body.unpack("<q", name)[0]
        elif kind == b"?":
            flag = body.take(1, name)
            if flag not in (b"\0", b"\1"):
                raise StateFormatError(f"the state's boolean {name!r} is {flag[0]}, not 0 or 1")
            values[name] = flag == b"\1"
        elif kind == b"D":
            n = body.unpack("<I", name)[0]
            if n * 8 > body.end - body.at:  # before building a format for n numbers
                raise StateFormatError(f"the state bytes are truncated (in {name})")
            values[name] = body.unpack(f"<{n}d", name)
        elif kind == b"s":
            n = body.unpack("<I", name)[0]
            try:
                values[name] = body.take(n, name).decode("utf-8")
            except UnicodeDecodeError:
                raise StateFormatError(f"the state's text {name!r} is not UTF-8") from None
        else:
            raise StateFormatError(f"the state's entry {name!r} has an unknown type {kind!r}")
    if body.at != body.end:
        raise StateFormatError(f"the state's payload has {body.end - body.at} bytes after its entries")
    if like is not None:
        _check_like(values, like)
    return values


def _check_like(values: Mapping[str, StateValue], like: Mapping[str, StateValue]) -> None:
    missing = sorted(set(like) - set(values))
    extra = sorted(set(values) - set(like))
    if missing or extra:
        raise StateFormatError(f"the state's entries do not match this FMU's (missing: "
                               f"{', '.join(missing) or 'none'}; unexpected: {', '.join(extra) or 'none'})")
    for name, mine in like.items():
        theirs = values[name]
        if _type_of(theirs) != _type_of(mine):
            raise StateFormatError(f"the state's {name!r} is of type {_type_of(theirs).decode()}, "
                                   f"this FMU's is {_type_of(mine).decode()}")
        if isinstance(mine, (tuple, list)) and len(theirs) != len(mine):
            raise StateFormatError(f"the state's {name!r} holds {len(theirs)} numbers, this FMU's "
                                   f"holds {len(mine)}")

