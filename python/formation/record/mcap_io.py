"""MCAP files of a recording: profile ``ros2``, schemas ``ros2msg``, messages ``cdr``,
chunked and zstd-compressed, with the summary (statistics, chunk and message indexes)
that lets Foxglove and ``ros2 bag`` seek without reading the whole file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from formation.errors import UserError
from formation.record import types
from formation.record.channels import Series

#: [bytes] uncompressed chunk size: about a second of a diamond run's channels.
CHUNK_SIZE = 1 << 20
#: Topics a late joiner must still get (transient-local in ROS 2).
LATCHED = {"/tf_static"}


#: rmw's "infinite" duration as rosbag2 (Humble) writes it.
_INFINITE = "\n    sec: 2147483647\n    nsec: 4294967295"


def _qos(topic: str) -> dict:
    """The offered QoS as rosbag2 keeps it (channel metadata and metadata.yaml): YAML with
    Humble's integer enums (history 1 keep-last, reliability 1 reliable, durability 1
    transient-local or 2 volatile, liveliness 1 automatic), which later releases read too."""
    durability = 1 if topic in LATCHED else 2
    return {"offered_qos_profiles": f"- history: 1\n  depth: 1\n  reliability: 1\n  durability: {durability}\n"
                                    f"  deadline:{_INFINITE}\n  lifespan:{_INFINITE}\n  liveliness: 1\n"
                                    f"  liveliness_lease_duration:{_INFINITE}\n"
                                    f"  avoid_ros_namespace_conventions: false\n"}


def write_mcap(path, series: list[Series], metadata: dict | None = None) -> Path:
    """Writes every message of ``series`` to ``path``, in time order (ties in the order
    of the list). ``metadata`` (str -> str) goes into a metadata record "formation"."""
    from mcap.writer import CompressionType, Writer  # noqa: PLC0415

    path = Path(path)
    try:
        fh = path.open("wb")
    except OSError as exc:
        raise UserError(f"{path}: cannot write: {exc.strerror or exc}") from None
    with fh:
        w = Writer(fh, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="formation")
        schema_ids, chan = {}, []
        for s in series:
            if s.typename not in schema_ids:
                schema_ids[s.typename] = w.register_schema(s.typename, "ros2msg", types.schema_text(s.typename))
            chan.append(w.register_channel(s.topic, "cdr", schema_ids[s.typename], _qos(s.topic)))
        stamps = np.concatenate([s.stamps for s in series]) if series else np.zeros(0, np.int64)
        cids = np.repeat(chan, [len(s) for s in series])
        payloads = [p for s in series for p in s.payloads]
        for i in np.argsort(stamps, kind="stable").tolist():   # time order, ties in list order
            t = int(stamps[i])
            w.add_message(int(cids[i]), t, payloads[i], t, sequence=0)
        if metadata:
            w.add_metadata("formation", {str(k): str(v) for k, v in metadata.items()})
        w.finish()
    return path


def read_series(path) -> dict[str, list]:
    """topic -> list of (log_time [ns], decoded message) of an MCAP file we can decode
    (ros2msg schemas whose types the typestore knows)."""
    from mcap.reader import make_reader  # noqa: PLC0415

    out: dict[str, list] = {}
    path = Path(path)
    try:
        fh = path.open("rb")
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    with fh:
        try:
            for schema, channel, message in make_reader(fh).iter_messages(log_time_order=True):
                if schema is None or channel.message_encoding != "cdr":
                    continue
                if schema.name not in types.typestore().fielddefs:
                    continue
                out.setdefault(channel.topic, []).append(
                    (message.log_time, types.deserialize(message.data, schema.name)))
        except Exception as exc:  # noqa: BLE001 (a truncated or foreign file: say which)
            raise UserError(f"{path}: not a readable MCAP file: {exc}") from None
    return out


def stamps_s(rows) -> np.ndarray:
    return np.array([t for t, _ in rows], dtype=np.int64) / 1e9


#: rosbag2's metadata.yaml version (Humble writes 5; later distributions read it).
BAG_METADATA_VERSION = 5


def write_bag_metadata(mcap_path, series: list[Series]) -> Path:
    """metadata.yaml beside ``mcap_path``: its directory is then a rosbag2 bag
    (``ros2 bag info DIR``, ``ros2 bag play DIR``, rosbags' Reader), the MCAP its one file."""
    import yaml  # noqa: PLC0415

    mcap_path = Path(mcap_path)
    stamps = [s.stamps for s in series if len(s)]
    start = int(min(s.min() for s in stamps)) if stamps else 0
    end = int(max(s.max() for s in stamps)) if stamps else 0
    count = sum(len(s) for s in series)
    def span():   # a new dict each time: no YAML anchors in the file
        return {"starting_time": {"nanoseconds_since_epoch": start}, "duration": {"nanoseconds": end - start}}

    info = {
        "version": BAG_METADATA_VERSION, "storage_identifier": "mcap", **span(), "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": s.topic, "type": s.typename, "serialization_format": "cdr",
                                "offered_qos_profiles": _qos(s.topic)["offered_qos_profiles"]},
             "message_count": len(s)} for s in series],
        "compression_format": "", "compression_mode": "",
        "relative_file_paths": [mcap_path.name],
        "files": [{"path": mcap_path.name, **span(), "message_count": count}],
    }
    out = mcap_path.parent / "metadata.yaml"
    try:
        out.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    except OSError as exc:
        raise UserError(f"{out}: cannot write: {exc.strerror or exc}") from None
    return out
