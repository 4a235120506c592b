"""What a record-by-record walk of a damaged ROS 2 bag yields (:class:`RawMessage`) and finds
(:class:`Ros2SalvageScan`), shared by :mod:`.mcap_salvage`, :mod:`.sqlite_salvage` and :mod:`.ros2_salvage`
(which re-exports both).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lasertherm.io.ros1_salvage import SalvagedConnection


@dataclass
class RawMessage:
    """One message as stored: connection id, receive time (ns), serialised CDR bytes."""

    conn_id: int
    log_time_ns: int
    data: bytes


@dataclass
class Ros2SalvageScan:
    """What a salvage walk found: connections, messages (in storage order) and the reasons for losses."""

    connections: dict[int, SalvagedConnection] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    bytes_read: int = 0
    file_size: int = 0
