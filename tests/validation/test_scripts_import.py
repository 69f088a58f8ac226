"""Every experiment script in validation/ still imports: a moved or renamed function breaks a
script silently otherwise (bench_free_space.py imported a private helper that had moved)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPTS = sorted((Path(__file__).resolve().parents[2] / "validation").glob("*.py"))


@pytest.mark.parametrize("path", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_the_module_imports_and_a_script_gives_its_usage(path: Path) -> None:
    sys.path.insert(0, str(path.parent))  # the scripts import their siblings by name
    try:
        spec = importlib.util.spec_from_file_location(f"_script_{path.stem}", path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module
        spec.loader.exec_module(module)  # the module level only: main() is behind __main__
    finally:
        sys.path.remove(str(path.parent))
    assert module.__doc__, "no docstring"
    if '__name__ == "__main__"' in path.read_text(encoding="utf-8"):  # a script, not a helper
        assert "python validation/" in module.__doc__, "a script's docstring gives its usage"
