"""Frames as column arrays: the unit every reader yields and the decoder consumes.

A ``FrameBatch`` keeps timestamps, identifiers and payloads in numpy arrays so that
decoding and profiling run vectorised instead of once per ``can.Message``.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np

#: Payload width of a batch; classic CAN fits, CAN FD frames widen the batch to 64.
CLASSIC_BYTES = 8


@dataclass
class FrameBatch:
    """``n`` frames: ``timestamp_s`` float64, ``arbitration_id`` uint32, ``dlc`` uint8, ``data`` (n, width) uint8."""

    timestamp_s: np.ndarray
    arbitration_id: np.ndarray
    dlc: np.ndarray
    data: np.ndarray
    is_extended: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def __post_init__(self) -> None:
        if self.is_extended.shape[0] != self.timestamp_s.shape[0]:
            self.is_extended = self.arbitration_id > 0x7FF

    def __len__(self) -> int:
        return int(self.timestamp_s.shape[0])

    def select(self, mask: np.ndarray) -> FrameBatch:
        return FrameBatch(
            self.timestamp_s[mask], self.arbitration_id[mask], self.dlc[mask], self.data[mask], self.is_extended[mask]
        )

    @staticmethod
    def empty(width: int = CLASSIC_BYTES) -> FrameBatch:
        return FrameBatch(
            np.zeros(0, np.float64), np.zeros(0, np.uint32), np.zeros(0, np.uint8), np.zeros((0, width), np.uint8)
        )

    @staticmethod
    def concat(batches: Iterable[FrameBatch]) -> FrameBatch:
        parts = [b for b in batches if len(b)]
        if not parts:
            return FrameBatch.empty()
        width = max(b.data.shape[1] for b in parts)
        data = [np.pad(b.data, ((0, 0), (0, width - b.data.shape[1]))) if b.data.shape[1] < width else b.data for b in parts]
        return FrameBatch(
            np.concatenate([b.timestamp_s for b in parts]),
            np.concatenate([b.arbitration_id for b in parts]),
            np.concatenate([b.dlc for b in parts]),
            np.concatenate(data),
            np.concatenate([b.is_extended for b in parts]),
        )

    def sorted_by_time(self) -> FrameBatch:
        if len(self) < 2 or bool(np.all(self.timestamp_s[1:] >= self.timestamp_s[:-1])):
            return self
        return self.select(np.argsort(self.timestamp_s, kind="stable"))


class BatchBuilder:
    """Collects frames one at a time (python-can readers) and hands them out as batches."""

    def __init__(self, batch_size: int = 65536) -> None:
        self.batch_size = batch_size
        self._reset()

    def _reset(self) -> None:
        self._ts: list[float] = []
        self._ids: list[int] = []
        self._ext: list[bool] = []
        self._payloads: list[bytes] = []

    def __len__(self) -> int:
        return len(self._ts)

    def add(self, timestamp_s: float, arbitration_id: int, payload: bytes, is_extended: bool) -> None:
        self._ts.append(timestamp_s)
        self._ids.append(arbitration_id)
        self._ext.append(is_extended)
        self._payloads.append(payload)

    def full(self) -> bool:
        return len(self._ts) >= self.batch_size

    def take(self) -> FrameBatch:
        n = len(self._ts)
        dlc = np.fromiter((len(p) for p in self._payloads), dtype=np.uint8, count=n)
        width = CLASSIC_BYTES if n == 0 or int(dlc.max()) <= CLASSIC_BYTES else 64
        data = np.zeros((n, width), dtype=np.uint8)
        if n:
            flat = np.frombuffer(b"".join(p.ljust(width, b"\0") for p in self._payloads), dtype=np.uint8)
            data[:] = flat.reshape(n, width)
        batch = FrameBatch(
            np.asarray(self._ts, dtype=np.float64),
            np.asarray(self._ids, dtype=np.uint32),
            dlc,
            data,
            np.asarray(self._ext, dtype=bool),
        )
        self._reset()
        return batch


def batches_from_messages(messages: Iterable, batch_size: int = 65536) -> Iterator[FrameBatch]:
    """Turn python-can ``Message`` objects into batches; error and remote frames carry no signals."""
    builder = BatchBuilder(batch_size)
    for msg in messages:
        if msg.is_error_frame or msg.is_remote_frame:
            continue
        builder.add(msg.timestamp, msg.arbitration_id, bytes(msg.data), msg.is_extended_id)
        if builder.full():
            yield builder.take()
    if len(builder):
        yield builder.take()
