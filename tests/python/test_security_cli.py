"""`formation security init`: the files a team needs, signed so that openssl verifies them
against the team's permissions CA, certificates under the identity CA, and user mistakes
as one-line errors (exit 2), never a traceback."""
import subprocess
import sys

import pytest

from formation.cli import main
from formation.security import init_team, subject


def openssl(*args):
    return subprocess.run(["openssl", *args], capture_output=True, text=True)


def test_init_writes_a_verifiable_team(tmp_path, capsys):
    out = tmp_path / "team"
    assert main(["security", "init", "--team", "robot1,robot2", "--operators", "teleop",
                 "--out", str(out), "--domain", "7"]) == 0
    assert "robot2" in capsys.readouterr().out
    for name in ("robot1", "robot2", "teleop"):
        d = out / name
        assert (d / "identity.key").stat().st_mode & 0o077 == 0
        r = openssl("verify", "-CAfile", str(d / "identity_ca.pem"), str(d / "identity.pem"))
        assert r.returncode == 0, r.stderr
        r = openssl("x509", "-in", str(d / "identity.pem"), "-noout", "-subject",
                    "-nameopt", "RFC2253")
        assert r.stdout.strip() == f"subject={subject(name)}"
        for doc in ("permissions", "governance"):
            r = openssl("smime", "-verify", "-in", str(d / f"{doc}.p7s"), "-text",
                        "-CAfile", str(d / "permissions_ca.pem"))
            assert r.returncode == 0, r.stderr
        assert not list(d.glob("*_ca.key")), "a CA key in a robot's folder"
        assert str(d / "identity.pem") in (d / "security.yaml").read_text()
    perm = (out / "robot1" / "permissions.xml").read_text()
    assert "<topic>rt/robot1/formation/*</topic>" in perm
    assert "<topic>rt/robot1/cmd_vel</topic>" in perm and "rt/robot2/cmd_vel" not in perm
    assert "<min>7</min><max>7</max>" in perm
    teleop = (out / "teleop" / "permissions.xml").read_text()
    publish = teleop.split("<publish>")[1].split("</publish>")[0]
    assert "rt/robot1/cmd_vel" in publish and "rt/robot2/cmd_vel" in publish
    assert "formation" not in publish and "rt/*" not in publish  # cannot pose as a robot
    gov = (out / "governance.xml").read_text()
    assert "<allow_unauthenticated_participants>false" in gov
    assert "<data_protection_kind>ENCRYPT" in gov


@pytest.mark.parametrize("argv, message", [
    (["--team", ""], "--team: name at least one robot"),
    (["--team", "robot1,robot-2"], "'robot-2' is not a namespace"),
    (["--team", "robot1,robot1"], "robot1 named twice"),
    (["--team", "robot1", "--operators", "robot1"], "robot1 named twice"),
    (["--team", "robot1", "--domain", "231"], "--domain: 231 is not in [0, 230]"),
    (["--team", "robot1", "--days", "0"], "--days: 0 must be in"),
])
def test_mistakes_are_one_line_errors(tmp_path, capsys, argv, message):
    assert main(["security", "init", "--out", str(tmp_path / "t"), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err


def test_a_non_empty_folder_is_not_overwritten_without_force(tmp_path, capsys):
    out = tmp_path / "team"
    init_team(out, ["robot1"])
    ca = (out / "ca" / "identity_ca.pem").read_bytes()
    assert main(["security", "init", "--team", "robot1", "--out", str(out)]) == 2
    assert "is not empty" in capsys.readouterr().err
    assert (out / "ca" / "identity_ca.pem").read_bytes() == ca
    assert main(["security", "init", "--team", "robot1", "--out", str(out), "--force"]) == 0
    assert (out / "ca" / "identity_ca.pem").read_bytes() != ca


def test_the_module_runs_as_a_command(tmp_path):
    r = subprocess.run([sys.executable, "-m", "formation", "security", "init", "--team",
                        "robot1", "--out", str(tmp_path / "t")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
