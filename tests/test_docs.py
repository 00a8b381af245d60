"""The documentation stands on its own: the docs site builds strictly (every warning an error) and offline, the
generated pages hold what the code defines, the package cites its own docs (not a file outside the repository),
and the README stays short with the test command `.ci/run` runs."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def _build(config: Path, site: Path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config), "-d", str(site)],
                          capture_output=True, text=True, cwd=config.parent, env=env, timeout=600)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    proc = _build(ROOT / "mkdocs.yml", out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "WARNING" not in proc.stderr, proc.stderr
    return out


@pytest.mark.slow
def test_site_builds_with_the_generated_reference(site):
    from dp_hev.model.parameter_reference import parameter_keys
    keys = (site / "keys" / "index.html").read_text()
    for row in parameter_keys():                          # the key table is generated from the records
        assert row["key"] in keys, row["key"]
    api = (site / "api" / "index.html").read_text()
    for name in ("dp_hev.dp.solver.solve", "dp_hev.dp.grid.Grid", "dp_hev.mission.scenario.Scenario",
                 "dp_hev.runs.store.open_run"):
        assert f'id="{name}"' in api, name
    from dp_hev.cli.app import build_parser
    cli = (site / "cli" / "index.html").read_text()           # every command's --help, from the parser itself
    commands = next(a for a in build_parser()._actions if a.dest == "command").choices
    for name in commands:
        assert f"usage: dp-hev {name}" in cli, name
    model = (site / "model" / "index.html").read_text()
    assert all(f"§{n}" in model for n in range(1, 7))


@pytest.mark.slow
def test_a_broken_link_fails_the_build(tmp_path):
    # negative control: the strict build is what catches a page that links nowhere
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    shutil.copy(ROOT / "mkdocs.yml", tmp_path / "mkdocs.yml")
    (tmp_path / "docs" / "index.md").write_text((ROOT / "docs" / "index.md").read_text()
                                                 + "\n[nowhere](no-such-page.md)\n")
    proc = _build(tmp_path / "mkdocs.yml", tmp_path / "site")
    assert proc.returncode != 0 and "no-such-page.md" in proc.stdout + proc.stderr


def test_the_package_cites_its_own_docs():
    cited = set()
    for folder in ("dp_hev", "grids", "scenarios"):
        for p in (ROOT / folder).rglob("*"):
            if p.suffix not in {".py", ".toml"}:
                continue
            text = p.read_text()
            assert "MODEL.md" not in text and "../shared" not in text, p
            cited |= set(re.findall(r"docs/([\w-]+\.md)", text))
    assert "model.md" in cited
    for page in cited:
        assert (ROOT / "docs" / page).exists(), page


def test_readme_is_short_and_runs_the_ci_command():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line.startswith("python3 -m venv")]
    assert len(ci) == 1 and ci[0] in readme
