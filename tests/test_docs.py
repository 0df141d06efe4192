"""The documentation: the site builds without a warning, every page is in its navigation, every module has
an API page, and the README stays short and links only to files that exist."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
README = ROOT / "README.md"
README_MAX_LINES = 300


def _nav_pages(node) -> list[str]:
    """Every page path named in mkdocs.yml's nav (nested lists of {title: page or [..]} or bare pages)."""
    if isinstance(node, str):
        return [node]
    if isinstance(node, list):
        return [p for item in node for p in _nav_pages(item)]
    if isinstance(node, dict):
        return [p for value in node.values() for p in _nav_pages(value)]
    return []


def _mkdocs_config() -> dict:
    # mkdocs.yml uses no YAML tags, so the safe loader reads it
    return yaml.safe_load((ROOT / "mkdocs.yml").read_text())


@pytest.mark.slow
def test_mkdocs_build_strict_passes(tmp_path):
    for module in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python"):
        if importlib.util.find_spec(module.split(".")[0]) is None or importlib.util.find_spec(module) is None:
            pytest.skip(f"{module} is not installed (pip install -e '.[docs]')")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    warnings = [line for line in proc.stderr.splitlines() if "WARNING" in line or "ERROR" in line]
    assert proc.returncode == 0, "mkdocs build --strict failed:\n" + "\n".join(warnings or [proc.stderr[-4000:]])


def test_readme_is_short():
    n = len(README.read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines; at most {README_MAX_LINES} (move detail to docs/)"


def test_every_docs_page_is_in_the_nav():
    nav = set(_nav_pages(_mkdocs_config()["nav"]))
    pages = {p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")}
    assert not pages - nav, f"docs pages missing from mkdocs.yml's nav: {sorted(pages - nav)}"
    assert not nav - pages, f"mkdocs.yml's nav names pages that do not exist: {sorted(nav - pages)}"


def _modules() -> list[str]:
    """Every module of the package, dotted; the cli's subcommand modules are documented in docs/cli.md."""
    out = []
    for f in sorted((ROOT / "deepcov").rglob("*.py")):
        parts = list(f.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__main__":
            continue
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if len(parts) == 3 and parts[1] == "cli" and parts[2] not in ("parser", "errors"):
            continue
        out.append(".".join(parts))
    return out


def test_every_module_has_an_api_page():
    documented = set()
    for page in [DOCS / "api.md", *(DOCS / "api").glob("*.md")]:
        documented |= set(re.findall(r"^::: ([\w.]+)", page.read_text(), flags=re.M))
    missing = ", ".join(m for m in _modules() if m not in documented)
    assert not missing, f"modules without an API entry (add '::: NAME' to docs/api/<subpackage>.md): {missing}"


def test_readme_links_point_at_files_that_exist():
    text = README.read_text()
    links = re.findall(r"\]\(([^)\s]+)\)", text)
    assert links, "the README links to the docs"
    bad = []
    for link in links:
        if re.match(r"[a-z]+:", link) or link.startswith("#"):
            bad.append(f"{link} (the README links only to files of the repository)")
            continue
        if not (ROOT / link.split("#")[0]).exists():
            bad.append(link)
    assert not bad, f"README links that do not resolve: {bad}"


def test_the_options_by_kind_table_is_the_one_the_kinds_declare():
    from deepcov.cli.parser import options_by_kind

    page = (DOCS / "cli.md").read_text()
    table = page.split("<!-- options-by-kind:start -->\n", 1)[1].split("\n<!-- options-by-kind:end -->", 1)[0]
    assert table == options_by_kind(), (
        "docs/cli.md's options table is stale: paste deepcov.cli.parser.options_by_kind()"
    )
