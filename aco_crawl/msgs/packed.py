"""A message kept serialised, its numbers written into the bytes in place: the simulator's state, 40 times a second.

rclpy converts a Python message to C and serialises it at every publish: 30-60 µs for an
Odometry or a 32-joint JointState here, more than the rest of the publish. A state
message's layout never changes (its frame ids and joint names are fixed at
construction, its sequences keep their lengths), so :class:`Packed` serialises it
once and then writes only its numbers into that CDR buffer, through numpy views at
the fields' byte offsets; ``publisher.publish(packed.data)`` sends the bytes as they
are (rclpy's publish of ``bytes``).

The offsets are found, not computed from the CDR rules: each field is serialised
once holding a sentinel value, whose bytes must be found exactly once in the
buffer (a layout that differs, e.g. another serialisation, fails loudly at
construction). No rclpy context is needed.
"""
import array
import struct
from typing import Mapping, Optional, Tuple

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

__all__ = ['Packed']

#: The CDR payload starts after the 4-byte encapsulation header; float64 fields are 8-aligned from there.
_HEADER = 4
#: Sentinels: doubles no state holds (distinct mantissas of a tiny negative number), and a stamp's two words.
_SENTINEL_BASE = -2.0 ** -900
_SEC, _NANOSEC = 0x3C5A7E11, 0x2B3C4D5E


def _resolve(msg, path: str) -> Tuple[object, str]:
    parts = path.split('.')
    for part in parts[:-1]:
        msg = getattr(msg, part)
    return msg, parts[-1]


def _find_once(buffer: bytes, pattern: bytes, what: str) -> int:
    at = buffer.find(pattern)
    if at < 0 or buffer.find(pattern, at + 1) >= 0:
        raise ValueError(f'Packed: the bytes of {what} are not found exactly once in the serialised message')
    return at


class Packed:
    """``msg`` serialised once; its float64 fields (scalars or fixed-length sequences) and stamps written in place.

    ``doubles`` maps a field's attribute path to its number of float64 values: a
    scalar (``'wrench.force.z'``: 1), a message of float64 fields only
    (``'pose.pose.orientation'``: 4, in their order) or a sequence, which keeps the
    length it has in ``msg`` (``'position'``). ``stamp`` names a builtin_interfaces/Time field
    (``'header.stamp'``). Everything else keeps its value in ``msg``.
    """

    def __init__(self, msg, doubles: Mapping[str, int], stamp: Optional[str] = None):
        self.msg_type = type(msg)
        original = serialize_message(msg)
        probe = deserialize_message(original, self.msg_type)     # a copy of msg to write sentinels into
        sentinels = {}
        k = 0
        for path, count in doubles.items():
            owner, name = _resolve(probe, path)
            values = [_SENTINEL_BASE * (1.0 + (k + i) * 2.0 ** -30) for i in range(count)]
            field = getattr(owner, name)
            if hasattr(field, 'get_fields_and_field_types'):         # a Point, Quaternion, Vector3: all float64
                types = field.get_fields_and_field_types()
                if len(types) != count or set(types.values()) != {'double'}:
                    raise ValueError(f'Packed: {path} is not {count} float64 fields')
                for attribute, value in zip(types, values):
                    setattr(field, attribute, value)
            elif count == 1 and not isinstance(field, (list, tuple, array.array, np.ndarray)):   # rclpy: array
                setattr(owner, name, values[0])
            else:
                if len(getattr(owner, name)) != count:
                    raise ValueError(f'Packed: {path} holds {len(getattr(owner, name))} values, not {count}')
                setattr(owner, name, values)
            sentinels[path] = values
            k += count
        if stamp is not None:
            time = getattr(*_resolve(probe, stamp))
            time.sec, time.nanosec = _SEC, _NANOSEC
        buffer = serialize_message(probe)
        if len(buffer) != len(original):
            raise ValueError('Packed: the message changes length with its values')
        self._buffer = bytearray(original)
        self._f64 = np.frombuffer(self._buffer, '<f8', offset=_HEADER, count=(len(self._buffer) - _HEADER) // 8)
        #: field path -> slice of self._f64 (its values are contiguous in the buffer)
        self._slices = {}
        for path, values in sentinels.items():
            offsets = [_find_once(buffer, struct.pack('<d', v), f'{path}[{i}]') for i, v in enumerate(values)]
            first = offsets[0]
            if (first - _HEADER) % 8 or offsets != list(range(first, first + 8 * len(values), 8)):
                raise ValueError(f'Packed: {path} is not a run of aligned float64 in the serialised message')
            start = (first - _HEADER) // 8
            self._slices[path] = slice(start, start + len(values))
        self._stamp = None
        if stamp is not None:
            at = _find_once(buffer, struct.pack('<iI', _SEC, _NANOSEC), stamp)
            self._stamp = np.frombuffer(self._buffer, '<i4', offset=at, count=1), \
                np.frombuffer(self._buffer, '<u4', offset=at + 4, count=1)

    def set(self, path: str, values) -> None:
        """Write a float64 field: a number, or as many numbers as the sequence holds."""
        self._f64[self._slices[path]] = values

    def set_stamp(self, sec: int, nanosec: int) -> None:
        """Write the stamp field (seconds, nanoseconds)."""
        self._stamp[0][0], self._stamp[1][0] = sec, nanosec

    @property
    def data(self) -> bytes:
        """Return the serialised message now, for ``publisher.publish``."""
        return bytes(self._buffer)

    def message(self):
        """Return the message now, deserialised (for a test or a look; the publish path never needs it)."""
        return deserialize_message(self.data, self.msg_type)
