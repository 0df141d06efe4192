"""Running the ``deepcov`` command inside the test process: its exit status, stdout and stderr.

Imported by the tests as ``from cli_run import one_line_error, run_cli, run_json`` (conftest puts this
folder on the path).
"""

from __future__ import annotations

import json

from deepcov.cli import main


def run_cli(capsys, argv) -> tuple[int, str, str]:
    """``deepcov ARGV``: (exit status, stdout, stderr)."""
    capsys.readouterr()
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def run_json(capsys, argv) -> dict:
    """``deepcov ARGV --json``, which must succeed: its one JSON object."""
    code, out, err = run_cli(capsys, [*argv, "--json"])
    assert code == 0, err
    return json.loads(out)


def one_line_error(capsys, argv, match: str | None = None) -> str:
    """``deepcov ARGV`` fails with status 2 and one line on stderr (containing ``match``); that line."""
    code, _, err = run_cli(capsys, argv)
    err = err.strip()
    assert code == 2, err
    assert err.startswith("deepcov: error:") and "\n" not in err, err
    assert match is None or match in err, err
    return err
