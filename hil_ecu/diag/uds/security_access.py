"""0x27 SecurityAccess, level 1 (requestSeed 0x01 / sendKey 0x02), extended and programming sessions.

Key algorithm (4-byte big-endian seed and key)::

    key = (rotl32(seed XOR 0x48494C45, 7) + 0x5EC0DE42 + level) mod 2**32

``0x48494C45`` is ASCII "HILE"; ``level`` is the requestSeed sub-function (0x01). A tester gets the
key from :func:`compute_key` (or :func:`udsoncan_security_algo` as udsoncan's ``security_algo``).

Sequence rules (ISO 14229-1 §9.4): requestSeed while unlocked returns an all-zero seed; a key
without a preceding seed → NRC 0x24; a wrong key → NRC 0x35 and the seed is spent; the
``security_attempts``-th wrong key → NRC 0x36 and a lockout of ``security_lockout_s`` during which
requestSeed (and sendKey) answer NRC 0x37.
"""

from __future__ import annotations

from typing import Any

from hil_ecu.diag.uds.core import NON_DEFAULT, NegativeResponse, Nrc, ServerState, Service

SECRET = 0x48494C45
ADDEND = 0x5EC0DE42
SEED_LENGTH = 4
LEVELS = (0x01,)


def compute_key(seed: bytes, level: int = 0x01) -> bytes:
    value = int.from_bytes(seed, "big") ^ SECRET
    rotated = ((value << 7) | (value >> 25)) & 0xFFFFFFFF
    return ((rotated + ADDEND + level) & 0xFFFFFFFF).to_bytes(4, "big")


def udsoncan_security_algo(level: int, seed: bytes, params: Any = None) -> bytes:
    """Signature udsoncan's ``security_algo`` client config expects."""
    return compute_key(seed, level)


def _request_seed(state: ServerState, level: int, request: bytes, now: float) -> bytes:
    sec = state.security
    if len(request) != 2:
        raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
    if now < sec.locked_until:
        raise NegativeResponse(Nrc.REQUIRED_TIME_DELAY_NOT_EXPIRED)
    if sec.unlocked_level == level:
        return bytes([0x67, level]) + bytes(SEED_LENGTH)
    seed = b"\x00" * SEED_LENGTH
    while seed == b"\x00" * SEED_LENGTH:
        seed = state.rng.getrandbits(32).to_bytes(4, "big")
    sec.seed, sec.seed_level = seed, level
    return bytes([0x67, level]) + seed


def _send_key(state: ServerState, level: int, request: bytes, now: float) -> bytes:
    sec = state.security
    if len(request) != 2 + SEED_LENGTH:
        raise NegativeResponse(Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT)
    if now < sec.locked_until:
        raise NegativeResponse(Nrc.REQUIRED_TIME_DELAY_NOT_EXPIRED)
    if sec.seed is None or sec.seed_level != level:
        raise NegativeResponse(Nrc.REQUEST_SEQUENCE_ERROR)
    expected = compute_key(sec.seed, level)
    sec.seed, sec.seed_level = None, None
    if bytes(request[2:]) != expected:
        sec.failed_attempts += 1
        if sec.failed_attempts >= state.config.security_attempts:
            sec.failed_attempts = 0
            sec.locked_until = now + state.config.security_lockout_s
            raise NegativeResponse(Nrc.EXCEEDED_NUMBER_OF_ATTEMPTS)
        raise NegativeResponse(Nrc.INVALID_KEY)
    sec.failed_attempts = 0
    sec.unlocked_level = level
    return bytes([0x67, level + 1])


def handle(state: ServerState, request: bytes, now: float) -> bytes:
    sub = request[1] & 0x7F
    if sub % 2:
        return _request_seed(state, sub, request, now)
    return _send_key(state, sub - 1, request, now)


SERVICE = Service(
    sid=0x27,
    name="SecurityAccess",
    handle=handle,
    nrcs=frozenset(
        {
            Nrc.SUB_FUNCTION_NOT_SUPPORTED,
            Nrc.INCORRECT_MESSAGE_LENGTH_OR_FORMAT,
            Nrc.CONDITIONS_NOT_CORRECT,
            Nrc.REQUEST_SEQUENCE_ERROR,
            Nrc.INVALID_KEY,
            Nrc.EXCEEDED_NUMBER_OF_ATTEMPTS,
            Nrc.REQUIRED_TIME_DELAY_NOT_EXPIRED,
            Nrc.SERVICE_NOT_SUPPORTED_IN_ACTIVE_SESSION,
        }
    ),
    sessions=NON_DEFAULT,
    subfunctions={sub: NON_DEFAULT for level in LEVELS for sub in (level, level + 1)},
)
