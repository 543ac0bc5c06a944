"""The README and the documentation site say what the code does now: short README with its pictures, no work
history or references to files that do not exist, every path written in them real, every shell command either
run here or marked with the reason it is not, generated reference pages as generated."""

from __future__ import annotations

import importlib.util
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
DOCS = REPO / "docs"
DOC_PAGES = sorted(DOCS.rglob("*.md"))
#: Where code and prose must not speak of work history or of files that are gone.
GREPPED = [REPO / "tracksim", REPO / "tracksim_controllers", REPO / "bench", DOCS, README]
#: The flat layout's modules and folders before the packages by role, and the design notes outside the repository.
STALE = [r"tracksim/(?:metrics|plant|seeding|materials|sensors|paths|sim|trajectory|kinematic)\.py",
         r"tracksim/experiments\b", r"tracksim\.experiments\b", r"(?<![\w/])controllers/", r"physics/soil\.py",
         r"(?<!\w)deformable_soil\b", r"(?<!\w)schema_reference\.py", r"\bparallel\.py", r"\b_soil_kernel\.c",
         r"tracksim/viz\b", r"(?<![\w.])design/", r"tracksim\.physics\.soil\b"]
HISTORY = [r"\bissue [0-9]", r"\bissues? #?[0-9]+\b", r"this round", r"last round", r"last stop",
           r"half an hour earlier"]
#: Shell blocks that the tests do not run have a line starting with this, then the reason (the first line, or the
#: last where the commands should come first).
NOT_RUN = "# not run by the tests"
#: The README, getting started and the tutorials of the site's navigation (a tutorial joins when it joins the nav).
SHELL_PAGES = [README, DOCS / "getting-started.md",
               *[DOCS / p for p in re.findall(r"^\s+- (?:[^:\n]+: )?(tutorials/[\w.-]+\.md)\s*$",
                                              (REPO / "mkdocs.yml").read_text(encoding="utf-8"), flags=re.M)]]


def _text_files() -> list[Path]:
    files: list[Path] = []
    for root in GREPPED:
        files += [root] if root.is_file() else [p for p in root.rglob("*") if p.suffix in (".py", ".md", ".c", ".yml")]
    return [f for f in files if "__pycache__" not in f.parts]


def test_readme_is_short_starts_with_the_two_commands_and_shows_two_made_pictures() -> None:
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 150
    first_block = re.search(r"```sh\n(.*?)```", text, flags=re.S).group(1)
    commands = [line.split("#")[0].strip() for line in first_block.splitlines() if not line.startswith("#")]
    assert commands[:2] == ["make run", "make test"]
    assert text.index("make run") < text.index("![")
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) >= 2
    makefile = (REPO / "Makefile").read_text(encoding="utf-8")
    figures = makefile.split("\nfigures:", 1)[1].split("\n\n", 1)[0]
    screenshots = (DOCS / "check_site.py").read_text(encoding="utf-8")
    for image in images:
        assert (REPO / image).is_file(), image
        made_by = screenshots if image.startswith("docs/screenshots/") else figures
        assert f'"{Path(image).name}"' in made_by or f"/{Path(image).name}" in made_by, \
            f"{image} is made neither by make figures nor by make docs-check"


@pytest.mark.parametrize("pattern", STALE + HISTORY)
def test_no_work_history_or_stale_path(pattern: str) -> None:
    hits = []
    for file in _text_files():
        for number, line in enumerate(file.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(pattern, line, flags=re.I) and file != Path(__file__):
                hits.append(f"{file.relative_to(REPO)}:{number}: {line.strip()}")
    assert hits == []


def test_the_grep_finds_what_it_looks_for() -> None:
    """The patterns above match the stale forms they stand for (a broken pattern would pass everything)."""
    samples = {"tracksim/metrics.py": STALE, "see shared/design/controllers.md": STALE,
               "in `controllers/conventions.py`": STALE, "Deformable soil (issue 9)": HISTORY,
               "a run half an hour earlier": HISTORY}
    for sample, patterns in samples.items():
        assert any(re.search(p, sample, flags=re.I) for p in patterns), sample
    assert not any(re.search(p, "tracksim_controllers/conventions.py", flags=re.I) for p in STALE)


#: A repository path written in prose or code: tracksim/…, scenarios/…, models/…, …
PATH = re.compile(r"(?<![\w./-])((?:tracksim|tracksim_controllers|scenarios|models|bench|tools|examples|tests|"
                  r"results|docs)/[\w./{},*<>-]*[\w*}>])")
#: Written like paths but not in the repository: Gymnasium's environment id.
NOT_PATHS = {"tracksim/PathFollow-v0"}


def _expand(path: str) -> list[str]:
    """``a/{b,c}.py`` -> [a/b.py, a/c.py]."""
    match = re.search(r"\{([^}]*)\}", path)
    if not match:
        return [path]
    return [p for option in match.group(1).split(",")
            for p in _expand(path[:match.start()] + option + path[match.end():])]


LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")
#: An upper-case path part stands for a value the reader chooses (``without-SOURCE``, ``DIR``).
PLACEHOLDER = re.compile(r"[<*]|[A-Z]{3,}")


def _nav_pages() -> list[Path]:
    """The pages of the site's navigation (mkdocs.yml), in order."""
    nav = re.findall(r"^\s+- (?:[^:\n]+: )?([\w/.-]+\.md)\s*$", (REPO / "mkdocs.yml").read_text(encoding="utf-8"),
                     flags=re.M)
    return [DOCS / p for p in nav]


def test_every_path_written_in_the_docs_exists() -> None:
    """Repository paths in the text (from the repository root) and link targets (from the page's folder; MkDocs
    --strict checks the site's own links again, this covers the README's too), on the README and every page of
    the site's navigation (a page joins the check when it joins the nav)."""
    missing = []
    for page in [README, *_nav_pages()]:
        text = page.read_text(encoding="utf-8")
        for target in LINK.findall(text):
            # results-files/ is where the site serves results/ (docs/hooks.py)
            resolved = (REPO / "results" / target.split("results-files/", 1)[1] if "results-files/" in target
                        else page.parent / target)
            if "://" not in target and not resolved.exists():
                missing.append(f"{page.relative_to(REPO)}: link {target}")
        # Python blocks are code a reader writes (a new module named in its first comment), not files of the tree
        prose = LINK.sub("]", re.sub(r"```python\n.*?```", "", text, flags=re.S))
        for written in sorted(set(PATH.findall(prose)) - NOT_PATHS):
            for path in _expand(written.rstrip(".")):
                if PLACEHOLDER.search(path):  # a pattern: the folder before it must exist
                    path = PLACEHOLDER.split(path)[0].rsplit("/", 1)[0]
                if not (REPO / path).exists():
                    missing.append(f"{page.relative_to(REPO)}: {written}")
    assert missing == []


def _shell_blocks(page: Path) -> list[str]:
    return re.findall(r"```sh\n(.*?)```", page.read_text(encoding="utf-8"), flags=re.S)


def test_every_shell_block_is_run_or_marked_with_a_reason() -> None:
    marked_without_reason = []
    for page in SHELL_PAGES:
        for block in _shell_blocks(page):
            for line in block.splitlines():
                if line.startswith(NOT_RUN) and not re.match(rf"{re.escape(NOT_RUN)}[^:]*: \S", line):
                    marked_without_reason.append(f"{page.relative_to(REPO)}: {line}")
    assert marked_without_reason == []
    assert sum(not _marked(b) for p in SHELL_PAGES for b in _shell_blocks(p)) >= 1


def _marked(block: str) -> bool:
    return any(line.startswith(NOT_RUN) for line in block.splitlines())


def _runnable() -> list[tuple[str, str]]:
    return [(f"{page.relative_to(REPO)}: {line.strip()}", line.strip())
            for page in SHELL_PAGES for block in _shell_blocks(page) if not _marked(block)
            for line in block.splitlines() if line.strip() and not line.startswith("#")]


@pytest.mark.parametrize("command", [c for _, c in _runnable()], ids=[i for i, _ in _runnable()])
def test_shell_commands_of_the_docs_run(command: str, tmp_path: Path) -> None:
    """Each unmarked command, as a reader types it, from a fresh directory (.venv/bin/ stands for this
    interpreter's bin directory)."""
    bin_dir = Path(sys.executable).parent
    line = command.split(" #")[0].replace(".venv/bin/", f"{bin_dir}/")
    env = dict(os.environ, MUJOCO_GL="disable", PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}")
    done = subprocess.run(line, shell=True, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{command}: exit {done.returncode}: {done.stderr[-2000:]}"
    for redirect in re.findall(r">\s*(\S+)", line):
        assert (tmp_path / redirect).stat().st_size > 0, redirect
    assert shlex.split(line)


def _module(path: Path):  # noqa: ANN202 - a module
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_cli_reference_page_is_generated_from_the_parsers() -> None:
    reference = _module(DOCS / "cli_reference.py")
    assert reference.PAGE.read_text(encoding="utf-8") == reference.cli_reference(), \
        "run `make docs-reference` and commit docs/reference/cli.md"
    from tracksim.cli import COMMANDS

    for name in COMMANDS:
        assert f"## `tracksim {name}`" in reference.PAGE.read_text(encoding="utf-8")


def test_every_page_of_the_nav_is_a_file() -> None:
    nav = _nav_pages()
    assert len(nav) >= 20
    assert [p for p in nav if not p.is_file()] == []


def test_your_controller_tutorial_shows_the_example_files_and_the_tested_commands() -> None:
    """The tutorial shows examples/pure_pursuit.toml as it is, and the commands tests/test_plugins.py runs."""
    page = (DOCS / "tutorials" / "your-controller.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```toml\n(.*?)```", page, flags=re.S)
    assert blocks and blocks[0] == (REPO / "examples" / "pure_pursuit.toml").read_text(encoding="utf-8")
    for command in ("tracksim run pure_pursuit.toml", "--controllers morin,pure_pursuit:PurePursuit",
                    "--set controllers.pp.lookahead_m=3"):
        assert command in page, command
