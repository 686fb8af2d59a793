"""CAN bus load of the cyclic exchange (CAN 2.0A frames, worst-case bit stuffing)."""
from __future__ import annotations


def frame_bits(n_bytes: int) -> float:
    """Bits on the wire of a CAN 2.0A data frame with ``n_bytes`` bytes, including the
    3-bit interframe space and worst-case bit stuffing of the stuffed fields."""
    stuffed = 34 + 8 * n_bytes                    # SOF..CRC, the fields that are stuffed
    return stuffed + (stuffed - 1) // 4 + 13      # + stuff bits + CRC del, ACK, EOF, IFS


def bus_load(n_nodes: int = 1, *, rate_hz: float = 1000.0, bitrate: int = 1_000_000,
             tpdo2: bool = True) -> float:
    """Fraction of the bus one cycle per ``rate_hz`` needs: per node an RPDO (6 bytes),
    TPDO1 (8) and, with the interferometer via the drive, TPDO2 (8); one SYNC (0).

    >>> round(bus_load(1), 2), round(bus_load(3), 2), round(bus_load(3, tpdo2=False), 2)
    (0.44, 1.21, 0.81)
    """
    per_node = frame_bits(6) + frame_bits(8) + (frame_bits(8) if tpdo2 else 0.0)
    return (n_nodes * per_node + frame_bits(0)) * rate_hz / bitrate
