"""What a new user copies to put formation-robot on a robot (issue 26, section 5): one
build command in the README and docs/deployment.md, and a systemd unit whose user and
Documentation= page the documented steps create. Text only: no build, no systemd."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
UNIT = ROOT / "apps" / "systemd" / "formation-robot@.service"


def robot_build_block(doc: Path) -> str:
    """The fenced bash block of `doc` that builds build/robot."""
    blocks = re.findall(r"```bash\n(.*?)```", doc.read_text(), re.S)
    found = [b for b in blocks if "-B build/robot" in b]
    assert len(found) == 1, f"{doc.name}: {len(found)} blocks build build/robot"
    return found[0]


def unit_values(key: str) -> list[str]:
    return [line.split("=", 1)[1].strip() for line in UNIT.read_text().splitlines() if line.startswith(key + "=")]


def test_readme_and_deployment_give_the_same_robot_build():
    readme = robot_build_block(ROOT / "README.md")
    assert readme == robot_build_block(ROOT / "docs" / "deployment.md")
    # every library apps/CMakeLists.txt finds is installed by the block
    for pkg in ("libeigen3-dev", "libopencv-dev", "libyaml-cpp-dev", "cyclonedds-dev", "cyclonedds-tools",
                "libzstd-dev", "cmake", "build-essential"):
        assert pkg in readme, pkg
    # the tests are off, so GoogleTest is not needed
    assert "-DFORMATION_BUILD_TESTS=OFF" in readme and "libgtest-dev" not in readme


def test_the_units_user_is_created_by_the_documented_steps():
    user, = unit_values("User")
    steps = (ROOT / "docs" / "deployment.md").read_text()
    useradd = [line for line in steps.splitlines() if line.startswith("sudo useradd ")]
    assert len(useradd) == 1 and useradd[0].split()[-1] == user, useradd
    assert unit_values("Group") == [user] and "--user-group" in useradd[0]
    assert f"-g {user} /etc/formation" in steps   # it may read its config


def test_the_units_documentation_page_is_installed():
    doc, = unit_values("Documentation")
    assert doc.startswith("file://")
    path = doc[len("file://"):]
    steps = (ROOT / "docs" / "deployment.md").read_text()
    assert f"sudo install -D -m 644 docs/deployment.md {path}" in steps
    # and by `cmake --install` with the default prefix /usr/local
    cmake = (ROOT / "apps" / "CMakeLists.txt").read_text()
    files = re.search(r"install\(FILES ([^)]*?)\s+DESTINATION share/doc/formation\)", cmake)
    assert files, "apps/CMakeLists.txt installs no docs to share/doc/formation"
    installed = files.group(1).split()
    assert "${PROJECT_SOURCE_DIR}/docs/deployment.md" in installed
    assert path == "/usr/local/share/doc/formation/deployment.md"
    # the pages it links to beside it go along, by both routes
    for page in sorted(set(re.findall(r"\]\(([a-z0-9_]+\.md)\)", steps))):
        assert f"${{PROJECT_SOURCE_DIR}}/docs/{page}" in installed, page
        assert f"sudo install -D -m 644 docs/{page} /usr/local/share/doc/formation/{page}" in steps, page
