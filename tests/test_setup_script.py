"""scripts/setup.sh builds the bookworm-backports source from the machine's own apt sources and names no host."""

import re
import subprocess
from pathlib import Path

import pytest

SETUP = Path(__file__).resolve().parents[1] / "scripts" / "setup.sh"

DEB822 = """\
Types: deb
URIs: http://mirror.example.net/debian-security
Suites: bookworm-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb deb-src
# a comment inside a stanza
URIs: https://mirror.example.net/debian http://second.example.net/debian
Suites: bookworm bookworm-updates
Components: main contrib
Signed-By: /etc/apt/keyrings/local-mirror.gpg
"""

ONE_LINE = """\
# deb http://commented.example.org/debian bookworm main
deb-src http://src.example.org/debian bookworm main
deb [arch=amd64 signed-by=/etc/apt/keyrings/corp.gpg] http://apt.corp.example/debian bookworm main non-free
deb http://apt.corp.example/debian bookworm-updates main
"""


def backports_line(codename: str, *files: Path) -> subprocess.CompletedProcess:
    cmd = f'source "{SETUP}"; backports_line {codename} ' + " ".join(f'"{f}"' for f in files)
    return subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=30)


@pytest.fixture
def sources(tmp_path):
    (tmp_path / "debian.sources").write_text(DEB822)
    (tmp_path / "corp.list").write_text(ONE_LINE)
    return tmp_path


def test_deb822_sources_give_the_mirror_uri_and_keyring(sources):
    r = backports_line("bookworm", sources / "debian.sources")
    assert r.returncode == 0, r.stderr
    assert r.stdout == ("deb [signed-by=/etc/apt/keyrings/local-mirror.gpg] https://mirror.example.net/debian "
                        "bookworm-backports main\n")


def test_one_line_sources_give_the_mirror_uri_and_keyring(sources):
    r = backports_line("bookworm", sources / "corp.list")
    assert r.returncode == 0, r.stderr
    assert r.stdout == "deb [signed-by=/etc/apt/keyrings/corp.gpg] http://apt.corp.example/debian bookworm-backports main\n"


def test_the_first_matching_file_wins(sources):
    r = backports_line("bookworm", sources / "corp.list", sources / "debian.sources")
    assert "apt.corp.example" in r.stdout


def test_a_disabled_stanza_is_skipped(tmp_path):
    f = tmp_path / "d.sources"
    f.write_text("Types: deb\nURIs: http://off.example/debian\nSuites: bookworm\nComponents: main\nEnabled: no\n\n"
                 "Types: deb\nURIs: http://on.example/debian\nSuites: bookworm\nComponents: main\n")
    r = backports_line("bookworm", f)
    assert r.stdout == "deb http://on.example/debian bookworm-backports main\n"


def test_no_entry_for_the_release_fails(sources):
    r = backports_line("trixie", sources / "debian.sources", sources / "corp.list")
    assert r.returncode != 0 and r.stdout == ""


def test_the_script_names_no_host_of_its_own():
    text = SETUP.read_text()
    assert not re.search(r"[a-z]+://", text), "setup.sh must derive mirror URIs from the machine's apt sources"


def test_the_generation_constraints_pin_every_package_the_rows_record():
    from scod_bench.core.versions import software_versions

    pins = {}
    for line in (SETUP.parents[1] / "constraints" / "v1.txt").read_text().splitlines():
        if line and not line.startswith("#"):
            name, _, version = line.partition("==")
            pins[name.lower().replace("_", "-")] = version
    recorded = {"sapien": "sapien", "mani_skill": "mani-skill", "numpy": "numpy", "opencv": "opencv-python-headless"}
    assert set(recorded.values()) | {"pyarrow", "datasets", "pillow"} <= set(pins)
    assert all(pins.values())
    versions = software_versions()
    for key, dist in recorded.items():
        if versions.get(key) is not None:  # the installed versions are the pinned ones (set-up's environment)
            assert versions[key] == pins[dist], (key, versions[key], pins[dist])


def test_source_files_are_those_that_exist_without_a_sources_list(tmp_path):
    """A deb822-only machine (no /etc/apt/sources.list) still yields a backports line."""
    (tmp_path / "sources.list.d").mkdir()
    (tmp_path / "sources.list.d" / "debian.sources").write_text(DEB822)
    (tmp_path / "sources.list.d" / "old.list.disabled").write_text(ONE_LINE)
    cmd = f'source "{SETUP}"; APT_ETC="{tmp_path}"; backports_line bookworm $(apt_source_files)'
    r = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert r.stdout == ("deb [signed-by=/etc/apt/keyrings/local-mirror.gpg] https://mirror.example.net/debian "
                        "bookworm-backports main\n")
