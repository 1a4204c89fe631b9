"""Runs recorded to MCAP (ROS 2 schemas, CDR) for Foxglove and ``ros2 bag``.

- :mod:`formation.record.channels`: the topics, their types, series of messages;
- :mod:`formation.record.sim`: a simulated run's channels; :mod:`.convert`: a robot's
  JSON-line log's; :mod:`.mcap_io`: the MCAP file, written and read back;
- :mod:`formation.record.live`: the same channels over the Foxglove WebSocket protocol.

Needs the ``record`` extra (``pip install formation[record]``): mcap, rosbags, and
foxglove-sdk for the live view.
"""

from __future__ import annotations

import importlib.util

from formation.errors import UserError

#: The modules each feature needs, by PyPI package.
NEEDS = {"mcap": "mcap", "rosbags": "rosbags", "foxglove": "foxglove-sdk"}


def require(*modules: str, what: str = "recording") -> None:
    """A UserError naming the extra when a module of the record extra is missing."""
    missing = [NEEDS.get(m, m) for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise UserError(f"{what} needs {', '.join(missing)}: pip install formation[record]")
