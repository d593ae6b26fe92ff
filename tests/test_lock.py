"""Installs are reproducible: ``constraints.txt`` (the lock, from ``scripts/refresh-lock.sh``)
pins every dependency, satisfies ``pyproject.toml``'s ranges, is what every install command
uses, and is what this test run has installed. A fresh clone passes in any folder."""

from __future__ import annotations

import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from tests.realdata import ENV_VAR, data_dir

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "constraints.txt"


def _locked() -> dict[str, Requirement]:
    pins: dict[str, Requirement] = {}
    for raw in LOCK.read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        req = Requirement(line)
        if req.marker is not None and not req.marker.evaluate():
            continue
        pins[canonicalize_name(req.name)] = req
    return pins


def _declared() -> list[Requirement]:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    project = meta["project"]
    lines = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        lines += extra
    for group in meta.get("dependency-groups", {}).values():
        lines += [g for g in group if isinstance(g, str)]
    # An extra that pulls in others (dev: "onelamp[server,lab]") names the project itself.
    own = canonicalize_name(project["name"])
    return [r for r in map(Requirement, lines) if canonicalize_name(r.name) != own]


def test_every_lock_entry_is_an_exact_pin() -> None:
    for req in _locked().values():
        specs = list(req.specifier)
        assert len(specs) == 1 and specs[0].operator == "==", f"{req} is not pinned with =="


def test_the_lock_satisfies_every_range_in_pyproject() -> None:
    pins = _locked()
    for req in _declared():
        if req.marker is not None and not req.marker.evaluate({"extra": ""}):
            continue
        name = canonicalize_name(req.name)
        assert name in pins, f"{req.name} is declared but not locked: run scripts/refresh-lock.sh"
        version = next(iter(pins[name].specifier)).version
        assert req.specifier.contains(version, prereleases=True), (
            f"the lock pins {req.name}=={version}, outside pyproject's '{req.specifier}'"
        )


def test_every_install_command_uses_the_lock() -> None:
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    dockerfile = (ROOT / "docker" / "Dockerfile").read_text()
    installs = re.findall(r"pip install[^\n&]*", readme + ci + dockerfile)
    assert installs
    for command in installs:
        assert "-c constraints.txt" in command, command


def test_this_environment_was_installed_from_the_lock() -> None:
    """Every locked package that is installed has the locked version (the dev tools too)."""
    for name, req in _locked().items():
        try:
            installed = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue  # an extra this environment did not ask for (dask)
        locked = next(iter(req.specifier)).version
        assert installed == locked, f"{name} {installed} installed, {locked} locked"


def _carry_working_tree_changes(clone: Path) -> None:
    """A developer's uncommitted edits and new files go into the clone (CI's tree is clean)."""
    diff = subprocess.run(
        ["git", "diff", "HEAD", "--binary"], cwd=ROOT, capture_output=True, check=True
    ).stdout
    if diff:
        subprocess.run(["git", "apply", "--binary", "-"], input=diff, cwd=clone, check=True)
    untracked = subprocess.run(
        ["git", "ls-files", "--others", "--exclude-standard", "-z"],
        cwd=ROOT,
        capture_output=True,
        check=True,
    ).stdout.split(b"\0")
    for rel in filter(None, (u.decode() for u in untracked)):
        (clone / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, clone / rel)


@pytest.mark.slow
def test_a_fresh_clone_in_an_arbitrary_folder_passes(tmp_path: Path) -> None:
    """A clone far from the developers' layout (no ``../shared`` beside it, a space in its
    path): the project's own checks pass there, and the real-data tests skip naming each
    data set's public source, or run from ``ONELAMP_TEST_DATA_DIR``."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    clone = tmp_path / "some place" / "onelamp"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    _carry_working_tree_changes(clone)
    env = {k: v for k, v in os.environ.items() if k != ENV_VAR}
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    where = subprocess.run(
        [sys.executable, "-c", "import server; print(server.__file__)"],
        cwd=clone,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    assert Path(where.stdout.strip()).is_relative_to(clone), "the clone must test its own code"

    def pytest_in_clone(*args: str, **extra_env: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", *args],
            cwd=clone,
            env={**env, **extra_env},
            capture_output=True,
            text=True,
            timeout=900,
        )

    checks = pytest_in_clone(
        "tests/test_lock.py",
        "tests/test_openapi.py",
        "tests/vision/test_real_frames.py",
        "-k",
        "not fresh_clone",
    )
    assert checks.returncode == 0, checks.stdout[-3000:] + checks.stderr[-2000:]
    assert "skipped" in checks.stdout and "lab11/vlc-localization" in checks.stdout, (
        "without ../shared the real-frame tests must skip naming their source"
    )
    if (data_dir() / "luxapose" / "camera.json").exists():
        real = pytest_in_clone(
            "tests/vision/test_real_frames.py", **{ENV_VAR: str(data_dir().resolve())}
        )
        assert real.returncode == 0 and "skipped" not in real.stdout, real.stdout[-3000:]
