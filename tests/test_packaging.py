"""Installs that keep working: bounded dependencies, a constraints file inside them, shipped data.

A fresh install broke once because ``manifold3d>=3.5`` picked up 4.0.0; these tests keep the
rules that prevent a repeat: every dependency has an upper bound, ``constraints.txt`` pins a
version inside every bound, the package list names every code package, and the data the main job
needs (default kitchen, catalogue, library) is found through :mod:`afford_sim.resources` in any
install, never by walking up from ``__file__``.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from afford_sim import resources
from afford_sim.errors import InputFileError

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
UNBOUNDED_OK = frozenset()
"""Dependencies allowed without an upper bound (none)."""


def _requirements() -> list[str]:
    project = PYPROJECT["project"]
    reqs = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        reqs += extra
    return reqs


def _name(req: str) -> str:
    return re.split(r"[<>=!~; \[]", req, maxsplit=1)[0].lower().replace("_", "-")


def _constraints() -> dict[str, str]:
    pins: dict[str, str] = {}
    for line in (ROOT / "constraints.txt").read_text(encoding="utf-8").splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"constraints.txt: {line!r} is not an exact pin (name==version)"
            pins[name.lower().replace("_", "-")] = version
    return pins


@pytest.mark.parametrize("req", _requirements())
def test_every_dependency_has_an_upper_bound(req: str) -> None:
    assert _name(req) in UNBOUNDED_OK or re.search(r"(<|==|~=)", req), (
        f"{req!r} has no upper bound: add '<NEXT_MAJOR' (a major release can break fresh installs)"
    )


def test_upper_bound_check_catches_an_open_requirement() -> None:
    assert not re.search(r"(<|==|~=)", "manifold3d>=3.5")


@pytest.mark.parametrize("req", _requirements())
def test_constraints_pin_a_version_inside_every_bound(req: str) -> None:
    requirements = pytest.importorskip("packaging.requirements")
    pins = _constraints()
    parsed = requirements.Requirement(req)
    name = parsed.name.lower().replace("_", "-")
    assert name in pins, f"constraints.txt does not pin {name}: regenerate it (see its header)"
    assert parsed.specifier.contains(pins[name], prereleases=True), (
        f"constraints.txt pins {name}=={pins[name]}, outside pyproject's {parsed.specifier}"
    )


def test_constraints_pin_the_cpu_torch_the_readme_names() -> None:
    assert _constraints()["torch"] == "2.13.0"
    assert "torch==2.13.0" in (ROOT / "README.md").read_text(encoding="utf-8")


def test_package_list_names_every_code_package() -> None:
    from setuptools import find_namespace_packages

    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    mapped = set(PYPROJECT["tool"]["setuptools"]["package-dir"])
    found = {p for p in find_namespace_packages(str(ROOT), include=["afford_sim*"])}
    assert found <= listed, f"packages missing from pyproject's list: {sorted(found - listed)}"
    assert listed == found | mapped, f"listed but not there: {sorted(listed - found - mapped)}"


def test_package_data_globs_match_the_data_folders() -> None:
    data = PYPROJECT["tool"]["setuptools"]["package-data"]
    for package, folder in PYPROJECT["tool"]["setuptools"]["package-dir"].items():
        for pattern in data[package]:
            assert list((ROOT / folder).glob(pattern)), f"{folder}/{pattern} matches no file"


def test_no_module_finds_the_checkout_by_walking_up_from_its_file() -> None:
    offenders = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in sorted((ROOT / "afford_sim").rglob("*.py"))
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if re.search(r"__file__\).*parents\[|parent\.parent", line)
    ]
    assert not offenders, f"use afford_sim.resources instead of the checkout path: {offenders}"


def test_shipped_data_is_found_from_any_working_directory(tmp_path: Path) -> None:
    code = (
        "from afford_sim import resources as r; "
        "print(r.default_kitchen_dir()); print(r.catalogue_path()); print(r.library_dir())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True
    ).stdout.split()
    kitchen, catalogue, library = map(Path, out)
    assert (kitchen / "scene.xml").is_file() and (kitchen / "annotations.json").is_file()
    assert catalogue.is_file()
    assert len(list(library.glob("*.npz"))) >= 80


def test_data_override_by_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "envs" / "default_kitchen").mkdir(parents=True)
    monkeypatch.setenv(resources.DATA_ENV, str(tmp_path))
    assert resources.data_folder("envs") == tmp_path / "envs"
    with pytest.raises(InputFileError, match="the default kitchen is not there"):
        resources.default_kitchen_dir()
    with pytest.raises(InputFileError, match="has no descriptors/ folder"):
        resources.library_dir()
    monkeypatch.setenv(resources.CACHE_ENV, str(tmp_path / "cache"))
    assert resources.cache_dir() == tmp_path / "cache"


@pytest.mark.slow
def test_wheel_carries_the_main_jobs_data(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path), str(ROOT)],
        check=True, capture_output=True,
    )  # fmt: skip
    (wheel,) = tmp_path.glob("afford_sim-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("scene.xml", "scene.ply", "annotations.json"):
        assert f"afford_sim/_data/envs/default_kitchen/{f}" in names
    assert "afford_sim/_data/descriptors/catalogue.toml" in names
    library = [n for n in names if n.startswith("afford_sim/_data/descriptors/library/")]
    assert len(library) == len(list((ROOT / "descriptors" / "library").glob("*.npz")))
    assert "afford_sim/resources.py" in names and "afford_sim/descriptors/tensor.py" in names
