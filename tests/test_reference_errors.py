"""The error contract, strictly: a user's bad file exits 1 with one ``Error:`` line — never famcli's
"internal error" (exit 2), whose line can contain the same words (issue 17)."""

from __future__ import annotations

import shutil

import pytest

from conftest import assert_user_error

ROUTE = "bob-example-databases/example_route"

MALFORMED_METADATA = {
    "unclosed flow sequence": "%YAML:1.0\n---\nmetadata:\n   type: route\n   times: [ 1, 2\n",
    "unclosed flow map": "%YAML:1.0\n---\nmetadata: { type: route\n",
    "bad indentation": "%YAML:1.0\n---\nmetadata:\n   type: route\n  camera: x\n     y: 2\n",
    "not a map": "%YAML:1.0\n---\nmetadata: 5\n",
    "MATLAB-style, broken": "metadata:\n   type: \"route\n",
    "binary junk": "\x00\x01\x02%YAML\xff",
}


def assert_user_error_exit_1(result, *fragments: str) -> None:
    """:func:`assert_user_error` plus: exit status 1 and not the internal-error report."""
    assert_user_error(result, *fragments)
    assert result.exit_code == 1, result
    assert "internal error" not in result.stderr, result.stderr


@pytest.mark.parametrize("case", sorted(MALFORMED_METADATA))
def test_malformed_bob_metadata_is_a_user_error(case, shared, tmp_path, cli):
    db = tmp_path / "db"
    shutil.copytree(shared(ROUTE), db)
    meta = db / "database_metadata.yaml"
    meta.chmod(0o644)
    meta.write_bytes(MALFORMED_METADATA[case].encode("latin-1"))
    res = cli("datasets", "import-bob", db, "-o", tmp_path / "out")
    assert_user_error_exit_1(res, "database_metadata.yaml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["db"]
