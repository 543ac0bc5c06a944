"""MkDocs hook: the committed result figures outside docs/ (results/**/*.png) served under results-files/, so the
result pages show the files the studies write instead of copies that could drift."""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File

REPO = Path(__file__).resolve().parents[1]


def on_files(files, config):  # noqa: ANN001, ANN201 - the MkDocs hook signature
    for png in sorted((REPO / "results").rglob("*.png")):
        uri = "results-files/" + png.relative_to(REPO / "results").as_posix()
        files.append(File.generated(config, uri, abs_src_path=str(png)))
    return files
