"""Camera.from_yaml and MarkSpec.from_json on hostile files (issue 22, items 7 and 8): each
is a one-line ValueError naming the file, never a crash, a hang or gigabytes of memory."""
import os

import pytest

import formation_cpp as fc

CAMERA_INFO = """image_width: 640
image_height: 480
camera_name: cam
camera_matrix:
  rows: 3
  cols: 3
  data: [525, 0, 319.5, 0, 525, 239.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0, 0, 0, 0, 0]
"""

MARK = ('{"id": 1, "radius_m": 0.1, "height_m": 0.2, "base_height_m": 0.1,'
        ' "texture_width_px": 1024, "texture_height_px": 256}')


def _load_camera(path):
    return fc.Camera.from_yaml(str(path))


def _load_mark(path):
    return fc.MarkSpec.from_json(str(path))


def test_good_files_still_load(tmp_path):
    (tmp_path / "cam.yaml").write_text(CAMERA_INFO)
    assert _load_camera(tmp_path / "cam.yaml").width == 640
    (tmp_path / "mark.json").write_text(MARK)
    assert _load_mark(tmp_path / "mark.json").radius_m == pytest.approx(0.1)


def _error_in_child(loader, path):
    """The loader's ValueError text, run in a child process: before the fix deep nesting
    crashed the interpreter (a stack overflow in OpenCV's parser), which must fail this
    test, not kill the test run."""
    import subprocess
    import sys
    code = ("import sys, formation_cpp as fc\n"
            f"try:\n    fc.{loader}(sys.argv[1])\nexcept ValueError as e:\n    print(e)\n")
    def limit_memory():  # reading /dev/zero used to grow without end: 4 GiB, then it fails
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))

    try:
        r = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True,
                           timeout=30, preexec_fn=limit_memory)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{loader}({path}) hangs")
    assert r.returncode == 0, f"{loader}({path}) died with {r.returncode}: {r.stderr[-500:]}"
    return r.stdout.strip()


@pytest.mark.parametrize("depth", [65, 50_000])
def test_deep_brackets_are_an_error_not_a_stack_overflow(tmp_path, depth):
    cam = tmp_path / "deep.yaml"
    cam.write_text(CAMERA_INFO + "extra: " + "[" * depth + "]" * depth + "\n")
    assert "deep.yaml: nested more than 64 levels" in _error_in_child("Camera.from_yaml", cam)
    mark = tmp_path / "deep.json"
    mark.write_text(MARK[:-1] + ', "extra": ' + "[" * depth + "]" * depth + "}")
    assert "deep.json: nested more than 64 levels" in _error_in_child("MarkSpec.from_json", mark)


def test_brackets_hidden_behind_quotes_are_still_counted(tmp_path):
    # Each level closes a quoted "]" that a quote-aware count would skip and a naive one
    # would count as a close: the bracket total still bounds the nesting.
    cam = tmp_path / "quoted.yaml"
    cam.write_text(CAMERA_INFO + "extra: " + '[ "]", ' * 5000 + "1" + "]" * 5000 + "\n")
    assert "quoted.yaml: more than 1024 '[' and '{'" in _error_in_child("Camera.from_yaml", cam)


def test_deep_block_nesting_is_an_error(tmp_path):
    cam = tmp_path / "block.yaml"
    cam.write_text(CAMERA_INFO + "extra:\n" + "- " * 50_000 + "1\n")
    assert "block.yaml: nested more than 64 levels deep (line 14" in _error_in_child("Camera.from_yaml", cam)


def test_a_key_given_twice_is_refused(tmp_path):
    cam = tmp_path / "dup.yaml"
    cam.write_text(CAMERA_INFO + "image_width: 320\n")
    with pytest.raises(ValueError, match=r"dup.yaml: image_width: given twice"):
        _load_camera(cam)
    nested = tmp_path / "dup2.yaml"
    nested.write_text(CAMERA_INFO.replace("  rows: 3\n  cols: 3\n  data: [525",
                                          "  rows: 3\n  rows: 2\n  cols: 3\n  data: [525", 1))
    with pytest.raises(ValueError, match=r"dup2.yaml: camera_matrix.rows: given twice"):
        _load_camera(nested)
    mark = tmp_path / "dup.json"
    mark.write_text(MARK[:-1] + ', "radius_m": 9}')
    with pytest.raises(ValueError, match=r"dup.json: radius_m: given twice"):
        _load_mark(mark)


@pytest.mark.parametrize("loader", ["Camera.from_yaml", "MarkSpec.from_json"])
def test_devices_fifos_and_directories_are_refused_at_once(tmp_path, loader):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, kind in [("/dev/zero", "a character device"), ("/dev/urandom", "a character device"),
                       (fifo, "a FIFO"), (tmp_path, "a directory")]:
        assert _error_in_child(loader, path) == f"{path}: is {kind}, not a regular file"


@pytest.mark.parametrize("loader", [_load_camera, _load_mark], ids=["camera_info", "mark_spec"])
def test_a_file_over_1_mib_is_refused_before_parsing(tmp_path, loader):
    big = tmp_path / "big"
    big.write_text(CAMERA_INFO + "#" * (1 << 20))
    with pytest.raises(ValueError, match=r"big: larger than 1048576 bytes"):
        loader(big)


@pytest.mark.parametrize("key, value, message", [
    ("texture_width_px", 2_000_000, "texture_width_px: must be 64..20000"),
    ("texture_height_px", 2_000_000, "texture_height_px: must be 26..20000"),
    ("texture_width_px", 3e9, "texture_width_px: out of range"),
    ("radius_m", 1e300, "radius_m: must be <= 10 m"),
    ("height_m", 50, "height_m: must be <= 10 m"),
])
def test_absurd_mark_geometry_is_refused(tmp_path, key, value, message):
    # A texture of 2e9 pixels a side passed, to be allocated once a mark was seen.
    import json
    data = json.loads(MARK)
    data[key] = value
    (tmp_path / "m.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match=message):
        _load_mark(tmp_path / "m.json")


def test_the_python_cli_refuses_fifos_and_devices_in_one_line(tmp_path):
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=os.pathsep.join(
        p for p in (os.environ.get("PYTHONPATH"), str(root / "python")) if p))
    fifo = tmp_path / "frame.png"
    os.mkfifo(fifo)
    (tmp_path / "cam.yaml").write_text(CAMERA_INFO)
    for args, needle in [
            (["mark", "detect", str(fifo), "--camera", str(tmp_path / "cam.yaml")], "frame.png: is a FIFO"),
            (["camera", "calibrate", str(fifo)], "frame.png: is a FIFO"),
            (["camera", "show", "/dev/zero"], "/dev/zero: is a character device"),
            (["mark", "detect", str(fifo), "--camera", "/dev/zero"], "/dev/zero: is a character device")]:
        r = subprocess.run([sys.executable, "-m", "formation", *args], capture_output=True, text=True,
                           env=env, timeout=60)
        assert r.returncode == 2, (args, r.stderr[-2000:])
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0], (args, r.stderr[-2000:])
