"""SAE J1939 addressing in a 29-bit CAN id: priority, parameter group number (PGN), source address.

    id = priority (3 bits) << 26 | EDP, DP (2) << 24 | PF (8) << 16 | PS (8) << 8 | SA (8)

For PF < 240 (PDU1) PS is the destination address and not part of the PGN; for PF >= 240
(PDU2) PS is the group extension and belongs to the PGN. A receiver matches a parameter group
by PGN and source address and ignores the priority (J1939-21: priority only arbitrates).
"""

from __future__ import annotations

from hydrodrive_ros.parameters import ParameterError

PRIORITY_SHIFT = 26
SA_MASK = 0xFF
PGN_SHIFT = 8
PDU2_MIN_PF = 240
ANY = "any"
MAX_SOURCE_ADDRESS = 253  # 254 = null address, 255 = global


def priority(frame_id: int) -> int:
    return (frame_id >> PRIORITY_SHIFT) & 0x7


def source_address(frame_id: int) -> int:
    return frame_id & SA_MASK


def pgn(frame_id: int) -> int:
    """The PGN of a 29-bit id (PDU1: destination address removed)."""
    raw = (frame_id >> PGN_SHIFT) & 0x3FFFF
    pf = (raw >> 8) & 0xFF
    return raw & 0x3FF00 if pf < PDU2_MIN_PF else raw


def make_id(prio: int, group: int, sa: int, destination: int = 0) -> int:
    """29-bit id from priority, PGN and source address (PDU1: ``destination`` in PS)."""
    pf = (group >> 8) & 0xFF
    ps = destination if pf < PDU2_MIN_PF else group & 0xFF
    return ((prio & 0x7) << PRIORITY_SHIFT) | ((group & 0x3FF00) << PGN_SHIFT) | (ps << 8) | (sa & SA_MASK)


def key(frame_id: int) -> tuple[int, int]:
    """What a receiver matches on: (PGN, source address), priority ignored."""
    return pgn(frame_id), source_address(frame_id)


def parse_source_address(text: str, name: str = "engine_source_address") -> int | None:
    """'0x00', '0', '17' -> the address; 'any' -> None (every source accepted); else ParameterError."""
    value = str(text).strip().lower()
    if value == ANY:
        return None
    try:
        address = int(value, 0)
    except ValueError:
        raise ParameterError(f"{name}: {text!r} is not a source address (0x00-0xFD) or 'any'") from None
    if not 0 <= address <= MAX_SOURCE_ADDRESS:
        raise ParameterError(f"{name}: {text!r} is outside the allowed range [0x00, 0xFD] (or 'any')")
    return address


def filter_mask(match_source: bool) -> int:
    """python-can ``can_mask`` for one parameter group: priority bits ignored, SA when ``match_source``."""
    mask = 0x1FFFFFFF & ~(0x7 << PRIORITY_SHIFT)
    return mask if match_source else mask & ~SA_MASK
