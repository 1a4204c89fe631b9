"""Writes the hand-made seeds of every fuzz corpus (fuzz/corpus/<target>/seed_*).
tools/fuzz.sh grows each corpus from them and keeps it minimised; run this again only
to change the seeds. Needs formation_cpp (built) and formation on the path for the
rendered detector images."""

import math
import struct
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "fuzz" / "corpus"
CONFIG = ROOT / "apps" / "config"


def put(target: str, name: str, data: bytes | str) -> None:
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / f"seed_{name}").write_bytes(data.encode() if isinstance(data, str) else data)


def robot_config():
    put("robot_config", "leader.yaml", (CONFIG / "leader.yaml").read_text())
    put("robot_config", "follower.yaml", (CONFIG / "follower.yaml").read_text())
    put("robot_config", "cmd_vel_leader.yaml",
        "robot: {id: 1, role: leader}\nleader: {source: cmd_vel}\n"
        "drive: {driver: odrive_can, can: {interface: slcan, channel: /dev/null}, node_ids: [3, 4]}\n"
        "communication: {domain: 5, max_incoming_v: 1.0}\nlog: {path: '-'}\n")
    put("robot_config", "two_cameras.yaml",
        "robot: {id: 2, role: follower}\nfollower: {leader_id: 1, slot: {l_m: 0.8, phi_deg: 180},"
        " mark_spec: mark.json}\ncameras:\n"
        "  - {source: 'frames/*.png', camera_info: camera_front.yaml, mount: {x_m: 0.1, yaw_deg: 0}}\n"
        "  - {source: 'b_%04d.png', camera_info: camera_front.yaml,"
        " mount: {x_m: -0.1, yaw_deg: 180, pitch_deg: 5}}\n")


def camera_info():
    put("camera_info", "ros.yaml", (CONFIG / "camera_front.yaml").read_text())
    put("camera_info", "opencv.yaml",
        "%YAML:1.0\n---\nimage_width: 320\nimage_height: 240\n"
        "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
        "   data: [ 262.5, 0., 159.5, 0., 262.5, 119.5, 0., 0., 1. ]\n"
        "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
        "   data: [ -0.2, 0.05, 0.001, 0.0, 0.0 ]\n")
    put("camera_info", "pitch.yaml",
        "image_width: 160\nimage_height: 120\ncamera_matrix: {rows: 3, cols: 3, data: "
        "[131.25, 0, 79.5, 0, 131.25, 59.5, 0, 0, 1]}\ndistortion_model: rational_polynomial\n"
        "distortion_coefficients: {rows: 1, cols: 8, data: [0.1, 0, 0, 0, 0, 0, 0, 0]}\npitch_deg: 12.5\n")


def mark_sidecar():
    put("mark_sidecar", "mark.json", (CONFIG / "mark.json").read_text())
    put("mark_sidecar", "zigzag_zones.json",
        '{"id": 7, "radius_m": 0.1, "height_m": 0.2, "base_height_m": 0.3, "texture_width_px": 1257,'
        ' "texture_height_px": 400, "azimuth_design": "zigzag", "fine_periods": 8, "edge_margin": 0.05,'
        ' "zones": {"top_colour": 0.1, "coarse_zone": 0.09, "guard_top": 0.02, "ring": 0.04,'
        ' "guard_bottom": 0.02, "fine_zone": 0.15, "bottom_colour": 0.1}, "top_bgr": [40, 40, 210],'
        ' "bottom_bgr": [170, 60, 20]}')


def detector_image():
    import formation_cpp as fc
    from formation import render as R

    # The fuzz target's cameras (detector_image.cpp): 160 x 120, f = 131.25 px; camera 1
    # has barrel distortion and looks 10 deg down.
    cams = [R.CameraModel(fx=131.25, fy=131.25, cx=79.5, cy=59.5, width=160, height=120),
            R.CameraModel(fx=131.25, fy=131.25, cx=79.5, cy=59.5, width=160, height=120,
                          dist=(-0.25, 0.08, 0.001, -0.001, 0.0), pitch=math.radians(10.0))]
    spec = fc.MarkSpec()
    views = [(0, 3, 0.6, 0.0, 0.5), (0, 40, 0.9, 0.2, 2.5), (1, 200, 0.7, -0.15, 4.0), (1, 9, 1.1, 0.1, 1.0)]
    for k, (cam, rid, d, bearing, azimuth) in enumerate(views):
        sc = R.Scene(camera=cams[cam])
        sc.robots = [R.place_robot(sc, rid, d, bearing, azimuth)]
        img, _ = R.render(sc, spec)
        h, w = img.shape[:2]
        put("detector_image", f"mark_{k}", bytes([cam, w - 1, h - 1]) + img.tobytes())
    put("detector_image", "odd_size", bytes([0, 7, 190]) + bytes(range(256)) * 3)


def slcan(node: int, cmd: int, data: bytes) -> bytes:
    return b"t%03X%d%s\r" % (node << 5 | cmd, len(data), data.hex().upper().encode())


def heartbeat(node: int, error: int, state: int) -> bytes:
    return slcan(node, 0x01, struct.pack("<IBBBB", error, state, 0, 0, 0))


def slcan_stream():
    healthy = b"".join(heartbeat(n, 0, 8) for n in (0, 1))
    put("slcan_stream", "healthy", bytes([7, 2]) + healthy * 6 + b"z\r\a" + healthy)
    put("slcan_stream", "axis_error", bytes([64, 5]) + healthy * 2 + heartbeat(1, 0x40, 1) + healthy)
    put("slcan_stream", "idle_then_closed", bytes([1, 1]) + heartbeat(0, 0, 1) + heartbeat(1, 0, 1) + healthy * 3)
    put("slcan_stream", "garbage", bytes([13, 15]) + b"T0000000118\rr0213\rt02\rt7FF8" + b"G" * 40 + b"\r" + healthy)


def odrive_ascii():
    # Byte 0: chunk size - 1. The target calls poll() then command() in turn, one chunk
    # each; command() sends the queries (axis0/axis1 current_state, then their errors), so
    # the first chunk arrives before any question and the answers follow in order.
    healthy = b"8\n8\n0\n0\n"
    put("odrive_ascii", "healthy", bytes([3]) + b"\n" * 4 + healthy * 6)
    put("odrive_ascii", "checksums", bytes([12]) + b"\n" * 13 + b"8 *14\n8 *14\n0 *0\n0 *0\n" * 3)
    put("odrive_ascii", "watchdog_trip", bytes([3]) + b"\n" * 4 + healthy * 2 + b"1\n8\n2048\n0\n" + healthy)
    put("odrive_ascii", "garbage", bytes([0]) + b"invalid property\n\r\n" + b"9" * 120 + b"\n-1\n8\n \n0x8\n" + healthy)


def plan_wire():
    # Byte 0: lag [10 ms], byte 1 bit 0: the step leads others; then the wire form of
    # formation/plan.hpp: version 1, steps, hold, 9 float32 LE (v, omega, accel, alpha,
    # v_lo, v_hi, omega_lo, omega_hi, period).
    def plan(lag, leads, steps, hold, *f):
        return bytes([lag, leads, 1, steps, hold]) + struct.pack("<9f", *f)
    put("plan_wire", "cruise", plan(10, 0, 10, 0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.6, -1.5, 1.5, 0.1))
    put("plan_wire", "accelerate_turn", plan(20, 1, 10, 0, 0.1, 0.2, 0.5, 1.0, 0.0, 0.4, -0.5, 0.8, 0.1))
    put("plan_wire", "brake_later", plan(0, 0, 255, 30, 0.5, -0.3, -0.5, 3.0, 0.0, 0.5, -0.3, 0.3, 0.05))
    put("plan_wire", "bad_version", bytes([10, 0, 2, 10, 0]) + struct.pack("<9f", *([0.1] * 9)))


def cdr_twist_stamped(sec, nsec, frame, lin, ang) -> bytes:
    s = frame.encode() + b"\0"
    body = struct.pack("<iiI", sec, nsec, len(s)) + s
    body += b"\0" * (-len(body) % 8)  # XCDR1: doubles on 8-byte boundaries of the body
    body += struct.pack("<6d", *lin, *ang)
    return b"\x00\x01\x00\x00" + body


def cdr_twist(lin, ang) -> bytes:
    return b"\x00\x01\x00\x00" + struct.pack("<6d", *lin, *ang)


def dds_sample():
    # Byte 0: bit 0 picks cmd_vel, bit 1 has the target stamp a velocity with the time now.
    put("dds_sample", "velocity", b"\x00" + cdr_twist_stamped(10, 5, "robot1/base_link", (0.3, 0, 0), (0, 0, 0.2)))
    put("dds_sample", "velocity_fresh", b"\x02" + cdr_twist_stamped(0, 0, "fuzzleader/base_link", (0.3, 0, 0), (0, 0, 0.2)))
    put("dds_sample", "velocity_fresh_nan", b"\x02" + cdr_twist_stamped(0, 0, "", (0.1, 0, 0), (0, float("nan"), 0)))
    put("dds_sample", "velocity_nan", b"\x00" + cdr_twist_stamped(0, 0, "", (float("nan"), 0, 0), (0, 0, 0)))
    put("dds_sample", "velocity_huge", b"\x00" + cdr_twist_stamped(0, 0, "x", (1e300, 0, 0), (0, 0, -7.0)))
    put("dds_sample", "cmd_vel", b"\x01" + cdr_twist((0.5, 0, 0), (0, 0, -0.4)))
    put("dds_sample", "cmd_vel_inf", b"\x01" + cdr_twist((0.1, float("inf"), 0), (0, 0, 0)))
    # Big-endian encapsulation (00 00): a peer of the other byte order.
    put("dds_sample", "cmd_vel_be", b"\x01" + b"\x00\x00\x00\x00" + struct.pack(">6d", 0.2, 0, 0, 0, 0, 0.1))


def scenario_yaml():
    builtin = ROOT / "python" / "formation" / "sim" / "scenarios"
    for name in ("diamond", "switching", "stop_and_go"):
        p = builtin / f"{name}.yaml"
        if p.exists():
            put("scenario_yaml", f"{name}.yaml", p.read_text())
    put("scenario_yaml", "tiny.yaml",
        "name: tiny\nduration_s: 0.3\nleader:\n  id: 1\n  path: [{type: line, speed_m_s: 0.3, duration_s: 1}]\n"
        "formation: {shape: column, ids: [1, 2], spacing_m: 0.9}\ninitial: {in_formation: {offset_m: 0.1}}\n")


if __name__ == "__main__":
    which = sys.argv[1:] or ["robot_config", "camera_info", "mark_sidecar", "detector_image", "plan_wire", "slcan_stream",
                             "odrive_ascii", "dds_sample", "scenario_yaml"]
    for w in which:
        globals()[w]()
        print(f"{w}: {len(list((CORPUS / w).glob('seed_*')))} seeds")
