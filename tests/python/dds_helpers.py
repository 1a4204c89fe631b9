"""What the robot DDS tests share: a Python participant on the robots' loopback domain,
prompt deletion of participants, and a camera that sees nothing (for followers that need
a camera to start but are tested on their DDS inputs)."""

from __future__ import annotations

import pytest

from robot_helpers import cyclone_config, dds_domain

cyclonedds = pytest.importorskip("cyclonedds")  # a declared test dependency (pyproject)
from cyclonedds.domain import DomainParticipant  # noqa: E402

CAMERA_INFO = """image_width: 640
image_height: 480
camera_name: test
camera_matrix: {rows: 3, cols: 3, data: [525.0, 0, 319.5, 0, 525.0, 239.5, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
"""


@pytest.fixture()
def participant(tmp_path, monkeypatch):
    """(DomainParticipant, Cyclone XML path) on the test's loopback configuration."""
    xml = cyclone_config(tmp_path)
    monkeypatch.setenv("CYCLONEDDS_URI", "file://" + str(xml))
    dp = DomainParticipant(dds_domain())
    yield dp, xml
    close(dp)


def close(*participants):
    """Deletes participants (and their writers) now, not at garbage collection: a
    transient-local sample left on a robot topic would reach the next test's robot."""
    for dp in participants:
        dp._delete(dp._ref)


def camera_on(tmp_path, image, x_m=0.0):
    """A VGA pinhole camera (camera_info written to tmp_path) reading `image`."""
    info = tmp_path / "camera.yaml"
    info.write_text(CAMERA_INFO)
    return {"name": "front", "source": str(image), "camera_info": str(info),
            "mount": {"x_m": x_m, "y_m": 0.0, "yaw_deg": 0.0}}


def blank_camera(tmp_path, x_m=0.1):
    """A camera that sees a grey frame: no mark, ever."""
    import cv2
    import numpy as np
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((480, 640, 3), 128, np.uint8))
    return camera_on(tmp_path, tmp_path / "blank.png", x_m)
