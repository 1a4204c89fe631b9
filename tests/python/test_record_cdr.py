"""The numpy batch CDR encoder writes exactly the bytes rosbags writes, for every type a
recording batches; the schemas are the ros2msg text ROS 2 bags store."""

import numpy as np
import pytest

pytest.importorskip("rosbags")

from formation.record import types  # noqa: E402
from formation.record.cdr import BatchEncoder  # noqa: E402

CASES = [
    ("geometry_msgs/msg/TwistStamped", {"header.frame_id": "robot1/base_link"}, {}),
    ("geometry_msgs/msg/PoseStamped", {"header.frame_id": "world"}, {}),
    ("nav_msgs/msg/Odometry", {"header.frame_id": "robot2/odom", "child_frame_id": "robot2/base_link"}, {}),
    ("formation_msgs/msg/FormationError", {"header.frame_id": "robot1/base_link", "leader": "robot1"}, {}),
    ("formation_msgs/msg/Detection", {"header.frame_id": "robot3/camera_0"}, {}),
    ("formation_msgs/msg/SafetyState", {"header.frame_id": "r/base_link", "mode": "leader_lost", "reason": "x"}, {}),
    ("formation_msgs/msg/Plan", {"header.frame_id": "robot12/base_link"}, {}),
    ("tf2_msgs/msg/TFMessage", {f"transforms.{i}.{k}": f"f{i}{k[:3]}" for i in range(3)
                                for k in ("header.frame_id", "child_frame_id")}, {"transforms": 3}),
]


def _values(enc, n, rng):
    vals = {}
    for path, (dt, _, shape) in enc.fields.items():
        size = (n, *shape)
        if dt.kind == "f":
            vals[path] = rng.normal(0, 10, size)
        elif path.endswith("nanosec"):
            vals[path] = rng.integers(0, 10**9, size)
        else:
            hi = 1 if dt.itemsize == 1 else 1000    # uint8 carries the bools: 0 or 1
            vals[path] = rng.integers(0, hi + 1, size)
    return vals


def _get(msg, path):
    for p in path.split("."):
        msg = msg[int(p)] if p.isdigit() else getattr(msg, p)
    return msg


@pytest.mark.parametrize("typename,strings,lengths", CASES, ids=[c[0] for c in CASES])
def test_batch_bytes_equal_rosbags(typename, strings, lengths):
    rng = np.random.default_rng(7)
    enc = BatchEncoder(typename, strings, lengths)
    n = 6
    vals = _values(enc, n, rng)
    out = enc.encode(n, vals)
    assert len(out) == n
    for i in (0, 3, 5):
        m = types.deserialize(out[i], typename)
        for path, v in vals.items():            # every number where it was put
            np.testing.assert_array_equal(np.asarray(_get(m, path), dtype=v.dtype), v[i])
        for path, s in strings.items():
            assert _get(m, path) == s
        assert types.serialize(m, typename) == out[i]   # and exactly rosbags' bytes


def test_strings_and_sequences_must_be_constant():
    with pytest.raises(ValueError, match="header.frame_id"):
        BatchEncoder("geometry_msgs/msg/TwistStamped")
    with pytest.raises(ValueError, match="transforms"):
        BatchEncoder("tf2_msgs/msg/TFMessage")
    enc = BatchEncoder("geometry_msgs/msg/TwistStamped", {"header.frame_id": "a"})
    with pytest.raises(KeyError, match="no numeric field"):
        enc.encode(1, {"twist.linear.w": 1.0})


def test_schema_text_has_its_dependencies_as_ros2_bags_store_them():
    text = types.schema_text("formation_msgs/msg/FormationError").decode()
    assert text.startswith("std_msgs/Header header\n")
    assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
    assert "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec" in text
    scene = types.schema_text("foxglove_msgs/msg/SceneUpdate").decode()
    for dep in ("SceneEntity", "CylinderPrimitive", "TextPrimitive", "LinePrimitive", "Color"):
        assert f"MSG: foxglove_msgs/{dep}\n" in scene
