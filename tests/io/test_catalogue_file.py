"""Reading catalogue files: TOML errors name the file and line; entry errors name the file."""

from __future__ import annotations

from pathlib import Path

import pytest

from afford_sim.errors import ConfigError, FileFormatError, InputFileError
from afford_sim.io.project.catalogue import (
    data_dir,
    default_catalogue_path,
    default_library_dir,
    read_catalogue,
)

GOOD = """format = 1
[[entry]]
name = "Place-bowl"
affordance = "Place"
object = "bowl"
scene = "table_top"
placement = { anchor = "table_top", lift_m = 0.003 }
"""


def test_reads_a_small_catalogue(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(GOOD, encoding="utf-8")
    catalogue = read_catalogue(path)
    assert catalogue.names() == ["Place-bowl"]


def test_default_paths_point_into_the_checkout() -> None:
    assert default_catalogue_path() == data_dir() / "catalogue.toml"
    assert default_library_dir() == data_dir() / "library"
    assert (data_dir().parent / "pyproject.toml").is_file()


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="file not found"):
        read_catalogue(tmp_path / "nope.toml")


def test_bad_toml_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text(GOOD.replace('object = "bowl"', "object = bowl"), encoding="utf-8")
    with pytest.raises(FileFormatError) as info:
        read_catalogue(path)
    assert f"{path}:5:" in str(info.value)
    assert "line 5" in str(info.value)
    assert info.value.path == str(path)


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes(GOOD.replace("bowl", "b\xf6wl").encode("latin-1"))
    with pytest.raises(FileFormatError, match="UTF-8"):
        read_catalogue(path)


def test_entry_errors_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(GOOD.replace('scene = "table_top"', 'scene = "tabel"'), encoding="utf-8")
    with pytest.raises(ConfigError, match=rf"{path}: catalogue entry 'Place-bowl'.*'scene'"):
        read_catalogue(path)


HUGE = "7" * 401  # float() of it raises OverflowError


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("placement = {", f"clip_scale = {HUGE}\nplacement = {{", "clip_scale"),
        ("placement = {", "clip_scale = 1e400\nplacement = {", "clip_scale"),
        ("placement = {", "n_object_points = 1000000000\nplacement = {", "n_object_points"),
        ("placement = {", f"n_scene_points = {HUGE}\nplacement = {{", "n_scene_points"),
        ("lift_m = 0.003", f"lift_m = -{HUGE}", "placement.lift_m"),
        ("lift_m = 0.003", "lift_m = 2e6", "placement.lift_m"),
        ("lift_m = 0.003", f"translation_m = [0, 0, {HUGE}]", "placement.translation_m"),
    ],
)
def test_absurd_numbers_are_config_errors_naming_the_entry(
    tmp_path: Path, old: str, new: str, field: str
) -> None:
    path = tmp_path / "c.toml"
    path.write_text(GOOD.replace(old, new), encoding="utf-8")
    with pytest.raises(ConfigError, match=rf"{path}: catalogue entry 'Place-bowl'.*'{field}'") as e:
        read_catalogue(path, check_placements=False)
    assert HUGE not in str(e.value)  # a 401-digit number is shown by its digit count


@pytest.mark.parametrize(
    ("value", "found"),
    [("[" * 50_000 + "]" * 50_000, "nested too deeply"), ("9" * 5000, "4300")],
)
def test_unparseable_values_are_file_format_errors(tmp_path: Path, value: str, found: str) -> None:
    path = tmp_path / "c.toml"
    path.write_text(GOOD + f"junk = {value}\n", encoding="utf-8")  # RecursionError, ValueError
    with pytest.raises(FileFormatError, match=found) as err:
        read_catalogue(path, check_placements=False)
    assert str(err.value).startswith(str(path)) and err.value.path == str(path)
