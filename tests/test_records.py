"""The generated records: all under docs/records/, each small and listed with its command."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "docs" / "records"
#: The largest file docs/records/ may hold (bytes).
LIMIT = 100_000
#: A row of docs/records/README.md's table: | `path` | command | what it is |
ROW = re.compile(r"^\| `([^`]+)` \| (.+?) \| (.+?) \|$")


def _table() -> dict[str, str]:
    """``{record path relative to docs/records: its command}`` from the folder's README."""
    rows = (ROW.match(line) for line in (RECORDS / "README.md").read_text().splitlines())
    return {m.group(1): m.group(2).strip() for m in rows if m}


def _records() -> list[Path]:
    return sorted(p for p in RECORDS.rglob("*") if p.is_file() and p.name != "README.md")


def test_every_record_is_under_100_kb():
    assert _records()
    large = {str(p.relative_to(RECORDS)): p.stat().st_size for p in _records()
             if p.stat().st_size >= LIMIT}
    assert large == {}


def test_every_record_is_listed_with_a_command_and_every_listed_one_exists():
    table = _table()
    files = {p.relative_to(RECORDS).as_posix() for p in _records()}
    assert files - set(table) == set()  # a record nobody says how to make
    assert set(table) - files == set()  # a row for a record that is not there
    assert [path for path, command in table.items() if "python " not in command
            and "drake-fxt " not in command and "the same" not in command] == []


def test_no_json_or_png_record_lies_in_docs_outside_records():
    stray = [p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").rglob("*")
             if p.suffix in (".json", ".png") and RECORDS not in p.parents]
    assert stray == []
