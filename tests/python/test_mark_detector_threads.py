"""One MarkDetector shared by Python threads: detect() releases the GIL, so the binding
must keep two calls on one detector from sharing its scratch buffers (issue 22, item 9:
a segfault in BlobLabeller::label). The threaded run happens in a child process, so
that a crash is a failed test and not a dead test session."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

fc = pytest.importorskip("formation_cpp")
pytest.importorskip("cv2")

CAM = dict(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480, dist=[0, 0, 0, 0, 0])
NAMES = set(fc.Rejection.__members__)  # reject_counts: one count per named reason

# Renders a few frames with one mark each, reads them once on one thread (the reference),
# then 4 threads read them again on the same detector while a fifth reads its getters.
CHILD = textwrap.dedent(
    """
    import json, sys, threading
    import formation_cpp as fc
    from formation import render as R

    CAM = json.loads(sys.argv[1])
    frames_per_thread = int(sys.argv[2])
    imgs = []
    for i in range(4):
        sc = R.Scene()
        sc.robots = [R.place_robot(sc, 10 + i, 1.0 + 0.5 * i, 0.2 - 0.1 * i, 1.3 * i)]
        imgs.append(R.render(sc, fc.MarkSpec())[0])
    det = fc.MarkDetector(fc.Camera(**CAM), fc.MarkSpec())

    def key(ds):
        return [(d.id, d.distance, d.bearing, d.azimuth, d.quality, d.azimuth_margin, d.box) for d in ds]

    ref = [key(det.detect(im)) for im in imgs]
    mismatches = []
    done = threading.Event()

    def work(k):
        for n in range(frames_per_thread):
            j = (n + k) % len(imgs)
            if key(det.detect(imgs[j])) != ref[j]:
                mismatches.append((k, n, j))

    def read_getters():
        while not done.is_set():
            assert det.last_time >= 0 and set(det.reject_counts) == NAMES
            assert det.camera.width == CAM["width"]

    workers = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    reader = threading.Thread(target=read_getters)
    reader.start()
    for t in workers:
        t.start()
    for t in workers:
        t.join()
    done.set()
    reader.join()
    print(json.dumps({"found": [len(r) for r in ref], "mismatches": len(mismatches),
                      "module": fc.__file__}))
    """
)


def test_four_threads_on_one_detector_match_one_thread():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(CAM), "40"], env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, f"child exited with {r.returncode} (a negative code is a signal):\n{r.stderr[-2000:]}"
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["found"] == [1, 1, 1, 1], "every reference frame must hold its mark"
    assert out["mismatches"] == 0


def test_camera_and_spec_are_copies():
    """A detector sized its buffers for its camera: Python must not be able to change it."""
    det = fc.MarkDetector(fc.Camera(**CAM), fc.MarkSpec())
    cam = det.camera
    cam.width = 7
    det.camera.height = 3
    det.spec.radius_m = 9.0
    assert det.camera.width == 640 and det.camera.height == 480
    assert det.spec.radius_m == fc.MarkSpec().radius_m
