"""DDS Security files for a formation team: ``formation security init``.

    formation security init --team robot1,robot2,robot3 --out secure/ [--operators teleop]

writes, with the ``openssl`` command-line tool (Debian package ``openssl``)::

    secure/ca/identity_ca.{pem,key}      the CA that signs every identity
    secure/ca/permissions_ca.{pem,key}   the CA that signs governance and permissions
    secure/<name>/                       everything robot (or operator) <name> needs:
        identity_ca.pem permissions_ca.pem governance.p7s
        identity.pem identity.key        its certificate (CN=<name>,O=formation) and key
        permissions.xml permissions.p7s  what it may publish and subscribe (signed)
        security.yaml                    the communication.security block for its config
    secure/governance.xml                the domain's rules, unsigned, for reading

The CA keys stay on the machine that made them: a robot gets its own folder only. Names
are the robots' namespaces (robot.namespace, ``robot<ID>`` by default). A robot <ns> may
publish ``rt/<ns>/formation/*`` (its velocity, and what joins it there), ``rt/<ns>/odom``
and ``rt/tf_static`` (its camera mounts) only, and
subscribe to ``rt/*/formation/*`` and its own ``rt/<ns>/cmd_vel``; an operator may publish
``rt/<robot>/cmd_vel`` for every robot of the team and subscribe to their velocities (and
use the topics every ROS 2 node creates: ros_discovery_info, rosout, parameters).
The governance refuses unauthenticated participants and protects discovery, liveliness
and the data (``--protection encrypt``, the default, or ``sign``). docs/deployment.md,
"DDS security", says how to use the files and what an attacker can still do.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import re
import secrets
import shutil
import subprocess
from pathlib import Path

from formation.errors import UserError

ORGANIZATION = "formation"
NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")  # a ROS 2 namespace component
DOMAIN_MAX = 230  # the largest domain id Cyclone 0.10's access control parser accepts


def subject(name: str) -> str:
    """The subject of a member's certificate, as permissions name it (RFC 4514 order)."""
    return f"CN={name},O={ORGANIZATION}"


def check_names(team: list[str], operators: list[str]) -> None:
    names = team + operators
    if not team:
        raise UserError("--team: name at least one robot (e.g. --team robot1,robot2)")
    for n in names:
        if not NAME_RE.match(n):
            raise UserError(f"--team/--operators: {n!r} is not a namespace (a letter, then "
                            "letters, digits or _, at most 63)")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise UserError(f"--team/--operators: {', '.join(dup)} named twice")


def openssl(*args: str, cwd: Path | None = None) -> None:
    exe = shutil.which("openssl")
    if exe is None:
        raise UserError("the openssl command is not installed (Debian: apt-get install openssl)")
    r = subprocess.run([exe, *args], cwd=cwd, capture_output=True, text=True)
    if r.returncode != 0:
        raise UserError(f"openssl {args[0]} failed: {r.stderr.strip()}")


def make_ca(key: Path, cert: Path, common_name: str, days: int) -> None:
    openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
            "-nodes", "-keyout", str(key), "-out", str(cert), "-days", str(days),
            "-subj", f"/O={ORGANIZATION}/CN={common_name}")
    key.chmod(0o600)


def make_identity(name: str, folder: Path, ca_cert: Path, ca_key: Path, days: int) -> None:
    key, csr, cert = folder / "identity.key", folder / "identity.csr", folder / "identity.pem"
    openssl("req", "-new", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
            "-nodes", "-keyout", str(key), "-out", str(csr),
            "-subj", f"/O={ORGANIZATION}/CN={name}")
    key.chmod(0o600)
    openssl("x509", "-req", "-in", str(csr), "-CA", str(ca_cert), "-CAkey", str(ca_key),
            "-set_serial", str(secrets.randbits(63)), "-days", str(days), "-out", str(cert))
    csr.unlink()


def sign(document: Path, out: Path, ca_cert: Path, ca_key: Path) -> None:
    """S/MIME signature in text mode, the form DDS Security reads (.p7s)."""
    openssl("smime", "-sign", "-text", "-in", str(document), "-out", str(out),
            "-signer", str(ca_cert), "-inkey", str(ca_key))


def domains_xml(domain: int | None, indent: str) -> str:
    lo, hi = (0, DOMAIN_MAX) if domain is None else (domain, domain)
    return f"{indent}<domains><id_range><min>{lo}</min><max>{hi}</max></id_range></domains>\n"


def governance_xml(domain: int | None, protection: str) -> str:
    kind = {"encrypt": "ENCRYPT", "sign": "SIGN"}[protection]
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- formation team governance (formation security init): only participants with an
     identity of the team's CA join; discovery, liveliness and data are protected. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
{domains_xml(domain, "      ")}      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>{kind}</discovery_protection_kind>
      <liveliness_protection_kind>{kind}</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>{kind}</metadata_protection_kind>
          <data_protection_kind>{kind}</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"""


def topics_xml(topics: list[str], indent: str) -> str:
    inner = "".join(f"{indent}  <topic>{t}</topic>\n" for t in topics)
    return f"{indent}<topics>\n{inner}{indent}</topics>\n"


def permissions_xml(name: str, publish: list[str], subscribe: list[str], domain: int | None,
                    days: int) -> str:
    now = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0, tzinfo=None)
    not_before = (now - _dt.timedelta(days=1)).isoformat()  # robots' clocks differ a little
    not_after = (now + _dt.timedelta(days=days)).isoformat()
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- What {name} may publish and subscribe (formation security init); all else is denied. -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{name}">
      <subject_name>{subject(name)}</subject_name>
      <validity><not_before>{not_before}</not_before><not_after>{not_after}</not_after></validity>
      <allow_rule>
{domains_xml(domain, "        ")}        <publish>
{topics_xml(publish, "          ")}        </publish>
        <subscribe>
{topics_xml(subscribe, "          ")}        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"""


def grants(name: str, team: list[str], operator: bool) -> tuple[list[str], list[str]]:
    """(publish, subscribe) DDS topic expressions of a member."""
    if operator:
        # Besides cmd_vel, what every ROS 2 node's rmw_cyclonedds creates (its graph topic,
        # rosout, parameter events and services), so that a teleop node can start at all.
        ros = ["ros_discovery_info", "rt/rosout", "rt/parameter_events", "rq/*", "rr/*"]
        return ([f"rt/{r}/cmd_vel" for r in team] + ros,
                ["rt/*/formation/*", "rt/*/odom", "rt/tf_static", "ros_discovery_info",
                 "rt/parameter_events", "rq/*", "rr/*"])
    # A robot's ROS 2 topics (docs/deployment.md, "ROS 2 tools and the robots"): its own
    # rt/<ns>/formation/* and odom, and /tf_static for its camera mounts.
    return ([f"rt/{name}/formation/*", f"rt/{name}/odom", "rt/tf_static"],
            ["rt/*/formation/*", f"rt/{name}/cmd_vel"])


def security_yaml(folder: Path) -> str:
    f = folder.resolve()
    return f"""# communication.security for {folder.name} (formation security init). Put these
# keys under `communication:` in its robot config; relative paths are relative to the
# config file, so after copying this folder next to it, `security/identity.pem` etc. work.
security:
  enabled: true
  identity_ca: {f / "identity_ca.pem"}
  identity_certificate: {f / "identity.pem"}
  private_key: {f / "identity.key"}
  permissions_ca: {f / "permissions_ca.pem"}
  governance: {f / "governance.p7s"}
  permissions: {f / "permissions.p7s"}
"""


def init_team(out: Path, team: list[str], operators: list[str] | None = None,
              domain: int | None = None, protection: str = "encrypt", days: int = 3650,
              force: bool = False) -> dict[str, Path]:
    """Writes the CA, governance and every member's folder under `out`; returns
    {name: folder}. Refuses a non-empty `out` unless `force` (a new CA replaces the old:
    every robot then needs its new folder)."""
    operators = list(operators or [])
    check_names(team, operators)
    if domain is not None and not 0 <= domain <= DOMAIN_MAX:
        raise UserError(f"--domain: {domain} is not in [0, {DOMAIN_MAX}]")
    if protection not in ("encrypt", "sign"):
        raise UserError(f"--protection: {protection!r} must be encrypt or sign")
    if not 1 <= days <= 36500:
        raise UserError(f"--days: {days} must be in [1, 36500]")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out: {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise UserError(f"--out: {out} is not empty (a second CA would not trust the "
                            "first one's robots); use --force to replace everything in it")
        shutil.rmtree(out)
    ca = out / "ca"
    ca.mkdir(parents=True)
    id_ca, id_key = ca / "identity_ca.pem", ca / "identity_ca.key"
    perm_ca, perm_key = ca / "permissions_ca.pem", ca / "permissions_ca.key"
    make_ca(id_key, id_ca, "formation identity CA", days)
    make_ca(perm_key, perm_ca, "formation permissions CA", days)
    gov = out / "governance.xml"
    gov.write_text(governance_xml(domain, protection))
    gov_p7s = out / "governance.p7s"
    sign(gov, gov_p7s, perm_ca, perm_key)
    folders = {}
    for name in team + operators:
        folder = out / name
        folder.mkdir()
        make_identity(name, folder, id_ca, id_key, days)
        publish, subscribe = grants(name, team, name in operators)
        perm = folder / "permissions.xml"
        perm.write_text(permissions_xml(name, publish, subscribe, domain, days))
        sign(perm, folder / "permissions.p7s", perm_ca, perm_key)
        for f in (id_ca, perm_ca, gov_p7s):
            shutil.copyfile(f, folder / f.name)
        (folder / "security.yaml").write_text(security_yaml(folder))
        folders[name] = folder
    return folders


def split_names(text: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def cmd_init(args: argparse.Namespace) -> int:
    folders = init_team(Path(args.out), split_names(args.team), split_names(args.operators or ""),
                        args.domain, args.protection, args.days, args.force)
    print(f"CA and governance: {Path(args.out) / 'ca'} (keep the keys off the robots)")
    for name, folder in folders.items():
        print(f"{name}: {folder} (communication.security in {folder / 'security.yaml'})")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("security", help="DDS Security: CA, identities, permissions")
    sub = p.add_subparsers(dest="security_command", metavar="ACTION")
    i = sub.add_parser("init", help="make the CA, every member's identity and permissions")
    i.add_argument("--team", required=True,
                   help="robot namespaces, comma-separated (e.g. robot1,robot2,robot3)")
    i.add_argument("--operators", default="",
                   help="operator identities allowed to publish every robot's cmd_vel")
    i.add_argument("--out", required=True, help="output folder (must be empty or new)")
    i.add_argument("--domain", type=int, default=None,
                   help="the one DDS domain id to allow (default: every domain)")
    i.add_argument("--protection", default="encrypt", choices=["encrypt", "sign"],
                   help="data, discovery and liveliness: encrypted and signed, or signed only")
    i.add_argument("--days", type=int, default=3650, help="validity of certificates [days]")
    i.add_argument("--force", action="store_true", help="replace a non-empty --out")
    i.set_defaults(func=cmd_init)
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])
