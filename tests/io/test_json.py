"""The one JSON parser of the file edge: every fault is a FileFormatError naming the file."""

from __future__ import annotations

from pathlib import Path

import pytest

import afford_sim.io._json as json_module
from afford_sim.errors import FileFormatError, InputFileError
from afford_sim.io._json import parse_json, read_json

KW = {"what": "a JSON test file", "remedy": "write it again"}


def test_valid_documents_parse_as_with_the_standard_parser() -> None:
    doc = parse_json('{"a": [1, -2, 2.5, 1e300, true, null], "b": "\\u00e9"}', "x.json", **KW)
    assert doc == {"a": [1, -2, 2.5, 1e300, True, None], "b": "é"}
    big = 10**300  # a huge seed still fits float64
    assert parse_json(str(big), "x.json", **KW) == big
    assert parse_json(b'{"k": 3}', "x.json", **KW) == {"k": 3}


@pytest.mark.parametrize(
    ("text", "found"),
    [
        ("[" * 50_000 + "]" * 50_000, "nesting too deep"),  # was RecursionError
        ('{"a": ' * 50_000 + "1" + "}" * 50_000, "nesting too deep"),
        ("1" * 401, "integer of 401 digits"),  # float() of it raises OverflowError
        ("-" + "9" * 5000, "integer of 5000 digits"),  # beyond CPython's 4300-digit limit
        ("[1e400]", "1e400, which overflows"),
        ("[NaN]", "non-standard literal NaN"),
        ("[-Infinity]", "non-standard literal -Infinity"),
        ("{not json", "syntax error"),
        ("", "syntax error"),
    ],
)
def test_hostile_text_is_refused(text: str, found: str) -> None:
    with pytest.raises(FileFormatError, match=found) as err:
        parse_json(text, "x.json", **KW)
    message = str(err.value)
    assert message.startswith("x.json: not a JSON test file: expected ")
    assert message.endswith("write it again") and err.value.path == "x.json"


def test_bytes_that_are_not_utf8_are_refused() -> None:
    with pytest.raises(FileFormatError, match="not UTF-8"):
        parse_json(b'{"a": "\xff"}', "x.json", **KW)


def test_nan_is_accepted_when_asked() -> None:
    doc = parse_json("[NaN, Infinity]", "x.json", **KW, allow_nan=True)
    assert doc[0] != doc[0] and doc[1] == float("inf")


def test_read_json_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "deep.json"
    path.write_text("[" * 100_000, encoding="utf-8")
    with pytest.raises(FileFormatError, match=r"deep\.json: .*nesting too deep") as err:
        read_json(path, **KW)
    assert err.value.path == str(path)


def test_read_json_refuses_a_huge_file_before_reading(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "big.json"
    path.write_text("[" + "1, " * 1000 + "1]", encoding="utf-8")
    monkeypatch.setattr(json_module, "MAX_JSON_BYTES", 1000)
    with pytest.raises(FileFormatError, match="nothing was read"):
        read_json(path, **KW)


def test_read_json_of_a_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="not found") as err:
        read_json(tmp_path / "gone.json", **KW)
    assert not isinstance(err.value, FileFormatError)
