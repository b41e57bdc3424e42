"""esu.jsonio: the shared JSON reading helpers raise the caller's error class with a clear message."""

from __future__ import annotations

import pytest

from esu.jsonio import check_major_version, loads_object, read_text_file


class _Err(ValueError):
    pass


def test_read_text_file(tmp_path):
    p = tmp_path / "a.json"
    p.write_text('{"x": 1}', encoding="utf-8")
    assert read_text_file(p, "thing", _Err) == '{"x": 1}'
    with pytest.raises(_Err, match=r"cannot read the thing file .*missing.json"):
        read_text_file(tmp_path / "missing.json", "thing", _Err)


def test_loads_object():
    assert loads_object('{"a": [1, 2]}', "thing", _Err) == {"a": [1, 2]}
    with pytest.raises(_Err, match="thing file is not valid JSON"):
        loads_object("{a:", "thing", _Err)
    with pytest.raises(_Err, match=r"thing JSON must be an object \(Thing.to_json\); found list"):
        loads_object("[1]", "thing", _Err, "Thing.to_json")


@pytest.mark.parametrize("found, ok", [("1.0", True), ("1.7", True), ("2.0", False), (None, False)])
def test_check_major_version(found, ok):
    d = {} if found is None else {"schema_version": found}
    if ok:
        check_major_version(d, "1.3", "thing", _Err)
    else:
        with pytest.raises(_Err, match=f"thing schema_version 1.x expected; found {found or 'none'}. Do X"):
            check_major_version(d, "1.3", "thing", _Err, "Do X")
