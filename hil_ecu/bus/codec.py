"""A fast codec compiled from a cantools message's signal layout.

cantools' ``encode``/``decode`` cost tens of microseconds per frame; a rig at 100x real time moves about a
million frames per WLTC, so each message gets a pair of straight-line functions generated from its DBC signal
layout (start bit, length, sign, scale, offset, limits). Rounding follows cantools (``round((phys - offset) /
scale)``), decoding returns ``raw * scale + offset`` exactly as cantools does, so both are bit-exact with it
(checked in ``tests/rig/test_codec.py``). Encoding saturates at the DBC's [min|max] instead of raising.
Messages the generator does not handle (Motorola byte order, multiplexing, float signals) fall back to cantools.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from cantools.database.can import Message

Encoder = Callable[[Mapping[str, float]], bytes]
Decoder = Callable[[bytes], dict[str, float]]


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _compilable(message: Message) -> bool:
    if message.is_multiplexed() or message.is_container:
        return False
    return all(s.byte_order == "little_endian" and not s.is_float for s in message.signals)


def _raw_limits(signal: Any) -> tuple[int, int]:
    """Raw range the bits can hold, narrowed to the DBC's physical [min|max] when given."""
    if signal.is_signed:
        low, high = -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    else:
        low, high = 0, (1 << signal.length) - 1
    bounds = []
    for physical in (signal.minimum, signal.maximum):
        bounds.append(None if physical is None else round((physical - signal.offset) / signal.scale))
    if bounds[0] is not None and bounds[1] is not None and signal.scale > 0:
        low, high = max(low, bounds[0]), min(high, bounds[1])
    return low, high


class FastCodec:
    """Encode/decode one message's signals; ``encode`` takes physical values, missing signals encode raw 0."""

    def __init__(self, message: Message):
        self.name = message.name
        self.length = message.length
        self.signal_names = tuple(s.name for s in message.signals)
        #: name -> (start bit, length, signed) for Intel-order signals
        self.layout: dict[str, tuple[int, int, bool]] = {
            s.name: (s.start, s.length, s.is_signed) for s in message.signals if s.byte_order == "little_endian"
        }
        self.compiled = _compilable(message)
        if self.compiled:
            self.encode, self.decode = _compile(message)
        else:
            self.encode = self._make_fallback_encode(message)
            self.decode = self._make_fallback_decode(message)

    @staticmethod
    def _make_fallback_encode(message: Message) -> Encoder:
        def encode(values: Mapping[str, float]) -> bytes:
            full = {name: values.get(name, 0) for name in (s.name for s in message.signals)}
            return bytes(message.encode(full, scaling=True, strict=False))

        return encode

    @staticmethod
    def _make_fallback_decode(message: Message) -> Decoder:
        def decode(data: bytes) -> dict[str, float]:
            return dict(message.decode(bytes(data), decode_choices=False))  # type: ignore[arg-type]

        return decode


def _compile(message: Message) -> tuple[Encoder, Decoder]:
    """Generate the straight-line encode/decode pair for an Intel-order, non-multiplexed message."""
    enc = ["def encode(v):", "    x = 0"]
    dec = ["def decode(data):", "    x = _from_bytes(data, 'little')", "    return {"]
    consts: dict[str, Any] = {"_from_bytes": int.from_bytes}
    for index, sig in enumerate(message.signals):
        start, length, mask = sig.start, sig.length, (1 << sig.length) - 1
        scale, offset = sig.scale, sig.offset
        low, high = _raw_limits(sig)
        s_name, o_name = f"_s{index}", f"_o{index}"
        consts[s_name], consts[o_name] = scale, offset
        if _is_int(scale) and _is_int(offset) and scale == 1 and offset == 0:
            enc.append(f"    r = round(v.get({sig.name!r}, 0))")
        else:
            enc.append(f"    r = round((v.get({sig.name!r}, {offset!r}) - {o_name}) / {s_name})")
        enc.append(f"    r = {low} if r < {low} else ({high} if r > {high} else r)")
        enc.append(f"    x |= (r & {mask}) << {start}")
        raw = f"((x >> {start}) & {mask})"
        if sig.is_signed:
            raw = f"((((x >> {start}) & {mask}) ^ {1 << (length - 1)}) - {1 << (length - 1)})"
        if _is_int(scale) and _is_int(offset) and scale == 1 and offset == 0:
            dec.append(f"        {sig.name!r}: {raw},")
        else:
            dec.append(f"        {sig.name!r}: {raw} * {s_name} + {o_name},")
    enc.append(f"    return x.to_bytes({message.length}, 'little')")
    dec.append("    }")
    namespace: dict[str, Any] = dict(consts)
    exec(compile("\n".join(enc) + "\n" + "\n".join(dec), f"<codec {message.name}>", "exec"), namespace)  # noqa: S102
    return namespace["encode"], namespace["decode"]
