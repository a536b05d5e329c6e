"""Sample times shared by the plant, the tendons and the in-process simulator.

ROS stamps are integer nanoseconds. To make a lockstep ROS run equal the in-process simulator
number for number, every component turns sample k into a stamp and a stamp into seconds with
these two functions only.
"""

from __future__ import annotations

NS_PER_S = 1_000_000_000


def sample_stamp_ns(k: int, rate_hz: float) -> int:
    """Stamp (ns) of sample k of a fixed-rate run starting at t = 0: round(k / rate * 1e9)."""
    return round(k * NS_PER_S / rate_hz)


def stamp_to_s(stamp_ns: int) -> float:
    """Seconds of an integer-nanosecond stamp."""
    return stamp_ns / NS_PER_S


def split_stamp(stamp_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of builtin_interfaces/Time for a stamp in ns (non-negative)."""
    return divmod(int(stamp_ns), NS_PER_S)
