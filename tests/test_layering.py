"""The dependency layers of house-style rule 2, checked by parsing every module's imports.

Order (a module may import its own layer and the layers below it)::

    errors/_typing/_checks/_version/resources/_data/kinds < geometry < scenes < descriptors
    < saliency/gpu < validation/sensing < pipeline < envs < evaluation; jobs (generic) at 0

``io``, ``viz``, ``cli``, ``commands`` and the package facade ``afford_sim/__init__.py`` are
edges: they may import anything, nothing in the layers may import
them. The core (the bottom layers through ``descriptors``) never imports heavy or edge-only
packages, not even lazily inside a function.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE_ROOT = Path(__file__).resolve().parents[1] / "afford_sim"

LAYERS: dict[str, int] = {
    "errors": 0, "_typing": 0, "_checks": 0, "_version": 0, "resources": 0, "_data": 0,
    "kinds": 0,
    "geometry": 1, "scenes": 2, "descriptors": 3, "saliency": 4, "validation": 5, "sensing": 5,
    "gpu": 4,  # torch paths of the core's computations (optional extra, imported lazily)
    "pipeline": 6,  # scan -> detect -> verify -> report: the main job's home
    "envs": 7,  # the gym env asks the pipeline
    "evaluation": 8,  # detection judged by independent truth: scans rooms, drops poses
    "jobs": 0,  # resumable batch runs (local processes or Ray): generic, below the pipeline
}  # fmt: skip
"""Layer of each top-level module or subpackage of afford_sim."""
EDGES = frozenset(
    {"io", "viz", "cli", "commands", "__init__"}
)
"""Modules and subpackages at the edges."""
EDGE_IMPORTS_ALLOWED: dict[str, frozenset[str]] = {
    "validation": frozenset({"io"}),
    "envs": frozenset({"io"}),
    "pipeline": frozenset({"io", "viz"}),  # reads the user's scene, writes the demo's files
    "evaluation": frozenset({"io"}),
    "jobs": frozenset({"io"}),  # atomic writes of each unit's results
}
"""Edges a layer may import: validation and the envs read the scene files users name (an env is
built by ``gymnasium.make`` from keyword arguments, so nothing above it could read them)."""
CORE_MAX_LAYER = LAYERS["descriptors"]
"""Layers up to here are the pure core (geometry, scenes, descriptors and below)."""
CORE_FORBIDDEN = frozenset({"mujoco", "gymnasium", "rerun", "open3d", "torch"})
"""Third-party packages the core never imports (besides afford_sim.io and afford_sim.viz)."""
IMPORT_TIME_FORBIDDEN = ("mujoco", "gymnasium", "rerun", "open3d", "torch", "trimesh", "manifold3d")
"""Packages that ``import afford_sim`` must not load."""


def _modules() -> list[Path]:
    return sorted(PACKAGE_ROOT.rglob("*.py"))


def _dotted(path: Path) -> str:
    parts = path.relative_to(PACKAGE_ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _unit(dotted: str) -> str:
    """Top-level unit of an afford_sim module name (``afford_sim.geometry.mesh`` -> geometry)."""
    parts = dotted.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import statement anywhere in the file."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = _dotted(path) if path.name == "__init__.py" else _dotted(path).rpartition(".")[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend((node.lineno, alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            found.append((node.lineno, module))
            if node.level and not node.module:  # from . import x: x may be a module
                found.extend((node.lineno, f"{module}.{a.name}") for a in node.names)
    return found


def test_import_parser_resolves_relative_imports(tmp_path: Path) -> None:
    src = PACKAGE_ROOT / "descriptors" / "bisector.py"
    found = dict((m, n) for n, m in imports_of(src))
    assert "afford_sim._checks" in found and "scipy.spatial" in found
    rel = PACKAGE_ROOT / "geometry" / "__init__.py"
    assert any(m.startswith("afford_sim.geometry.") for _, m in imports_of(rel))


def test_every_unit_has_a_layer() -> None:
    units = {_unit(_dotted(p)) for p in _modules()}
    unknown = units - set(LAYERS) - EDGES
    assert not unknown, f"add {sorted(unknown)} to LAYERS or EDGES in tests/test_layering.py"


def _violations(path: Path) -> list[str]:
    unit = _unit(_dotted(path))
    if unit in EDGES:
        return []
    layer = LAYERS[unit]
    rel = path.relative_to(PACKAGE_ROOT.parent)
    bad = []
    for line, module in imports_of(path):
        top = module.split(".")[0]
        if top == "afford_sim":
            target = _unit(module)
            if target in EDGES and target not in EDGE_IMPORTS_ALLOWED.get(unit, frozenset()):
                bad.append(f"{rel}:{line} imports the edge {module}")
            elif LAYERS.get(target, -1) > layer:
                bad.append(f"{rel}:{line} ({unit}) imports the higher layer {module}")
        elif layer <= CORE_MAX_LAYER and top in CORE_FORBIDDEN:
            bad.append(f"{rel}:{line} (core: {unit}) imports {module}")
    return bad


KNOWN_VIOLATIONS: dict[str, str] = {}
"""Module path (relative to the checkout) -> reason, for violations reported but not yet fixed."""


def _module_params() -> list[object]:
    params = []
    for path in _modules():
        rel = str(path.relative_to(PACKAGE_ROOT.parent))
        marks = []
        if rel in KNOWN_VIOLATIONS:
            marks.append(pytest.mark.xfail(strict=True, reason=KNOWN_VIOLATIONS[rel]))
        params.append(pytest.param(path, id=rel, marks=marks))
    return params


@pytest.mark.parametrize("path", _module_params())
def test_no_upward_or_forbidden_imports(path: Path) -> None:
    assert _violations(path) == []


def test_the_check_catches_violations(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # A fake package laid out like afford_sim, with one violation of each kind.
    root = tmp_path / "afford_sim"
    (root / "geometry").mkdir(parents=True)
    (root / "geometry" / "bad.py").write_text(
        "import numpy\n"
        "from afford_sim.descriptors.tensor import InteractionTensor\n"
        "from ..io import read_ply\n"
        "def f():\n    import mujoco\n",
        encoding="utf-8",
    )
    (root / "geometry" / "good.py").write_text(
        "from afford_sim.errors import ShapeError\nfrom . import mesh\n", encoding="utf-8"
    )
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE_ROOT", root)
    bad = _violations(root / "geometry" / "bad.py")
    assert len(bad) == 3, bad
    assert any("higher layer afford_sim.descriptors" in b for b in bad)
    assert any("edge afford_sim.io" in b for b in bad)
    assert any("imports mujoco" in b for b in bad)
    assert _violations(root / "geometry" / "good.py") == []


def test_import_afford_sim_loads_no_heavy_dependency() -> None:
    code = (
        "import json, sys\nimport afford_sim\nprint(json.dumps(sorted(m for m in sys.modules)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    loaded = set(json.loads(out))
    assert "afford_sim" in loaded and "numpy" in loaded
    heavy = sorted(m for m in loaded if m.split(".")[0] in IMPORT_TIME_FORBIDDEN)
    assert heavy == [], heavy


def test_cli_module_imports_no_heavy_dependency() -> None:
    # `afford-sim --help` must stay fast: building the parser loads no heavy package either.
    code = (
        "import json, sys\n"
        "from afford_sim import cli\n"
        "cli._build_parser()\n"
        "print(json.dumps(sorted(m for m in sys.modules)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    heavy = sorted(m for m in json.loads(out) if m.split(".")[0] in IMPORT_TIME_FORBIDDEN)
    assert heavy == [], heavy


def test_the_pipeline_may_not_reach_the_command_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The edges (commands, cli) import the pipeline, never the other way round; and nothing
    # below the pipeline imports it.
    root = tmp_path / "afford_sim"
    for unit, body in (("pipeline", "from afford_sim.commands._output import scene_options\n"),
                       ("validation", "from afford_sim.pipeline.verify import verify\n"),
                       ("jobs", "import afford_sim.pipeline.batch\n"),
                       ("commands", "from afford_sim.pipeline import detect\n")):  # fmt: skip
        (root / unit).mkdir(parents=True)
        (root / unit / "m.py").write_text(body, encoding="utf-8")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE_ROOT", root)
    assert any("edge afford_sim.commands" in b for b in _violations(root / "pipeline" / "m.py"))
    assert any("higher layer" in b for b in _violations(root / "validation" / "m.py"))
    assert any("higher layer" in b for b in _violations(root / "jobs" / "m.py"))
    assert _violations(root / "commands" / "m.py") == []
