"""Compile the report's LaTeX tables with pdflatex: one PDF of every table (``make paper-pdf``).

Each generated ``.tex`` file is a fragment (booktabs tables) for ``\\input`` into a paper that
loads ``booktabs`` and ``graphicx``; :func:`document` wraps fragments in the smallest such
paper. pdflatex runs in a temporary directory (its ``.aux``/``.log`` stay out of the report),
with ``SOURCE_DATE_EPOCH`` fixed so the same tables give the same PDF.

    python -m cmpbench.report.latex results/paper      # -> results/paper/report/tables.pdf
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from cmpbench.report.tables import tex_escape
from cmpbench.types import CmpbenchError

#: A plain portrait ``article`` at its own (10 pt, default) text width with the two packages the
#: tables need: the page every table must fit at ``\small`` (:func:`cmpbench.report.tables.to_latex`)
#: and the paper every fragment must compile in (each flushes its floats itself:
#: :func:`cmpbench.report.tables.tex_fragment`).
PREAMBLE = r"""\documentclass[10pt]{article}
\usepackage{booktabs}
\usepackage{graphicx}
\begin{document}
"""


def document(fragments: list[Path], title: str = "") -> str:
    """A standalone document that inputs each fragment (``title`` as the running head);
    floats are flushed after each file."""
    body = [rf"\pagestyle{{myheadings}}\markright{{{tex_escape(title)}}}" if title else ""]  # floats go on top
    for f in fragments:
        body += [rf"\input{{{f.resolve().as_posix()}}}", r"\clearpage"]
    return PREAMBLE + "\n".join(body) + "\n\\end{document}\n"


def pdflatex(tex: str, pdf: Path) -> tuple[Path, int, list[str]]:
    """Compile ``tex`` (the text of a document) into ``pdf``; returns it, its page count and
    pdflatex's overfull-box warnings. A LaTeX error raises :class:`CmpbenchError` with the
    first error line of pdflatex's log."""
    exe = shutil.which("pdflatex")
    if exe is None:
        raise CmpbenchError("pdflatex is not on the PATH; install TeX Live (Debian: apt-get install "
                            "texlive-latex-base texlive-latex-recommended)")
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "doc.tex").write_text(tex)
        env = {**os.environ, "SOURCE_DATE_EPOCH": "0", "FORCE_SOURCE_DATE": "1"}
        done = subprocess.run([exe, "-interaction=nonstopmode", "-halt-on-error", "-no-shell-escape", "doc.tex"],
                              cwd=tmp, capture_output=True, text=True, env=env, timeout=120)
        log = (Path(tmp) / "doc.log").read_text(errors="replace") if (Path(tmp) / "doc.log").exists() else done.stdout
        if done.returncode != 0:
            first = next((line for line in log.splitlines() if line.startswith("!")), log[-300:])
            raise CmpbenchError(f"pdflatex failed: {first.strip()}")
        pdf.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(Path(tmp) / "doc.pdf", pdf)
    pages = re.search(r"Output written on doc\.pdf \((\d+) pages?", log.replace("\n", ""))
    return pdf, int(pages.group(1)) if pages else 0, [line for line in log.splitlines() if line.startswith("Overfull")]


def report_fragments(report: Path) -> list[Path]:
    """Every ``.tex`` file the report wrote, results tables first."""
    files = sorted(Path(report).glob("*.tex"))
    return sorted(files, key=lambda f: f.name != "tables.tex")


def tables_pdf(directory: Path) -> tuple[Path, int, list[str]]:
    """``directory/report/tables.pdf``: every LaTeX table of the report in one PDF (see :func:`pdflatex`)."""
    report = Path(directory) / "report"
    fragments = report_fragments(report)
    if not fragments:
        raise CmpbenchError(f"{report} has no .tex tables; run `cmpbench report {directory}` first")
    return pdflatex(document(fragments, title=f"cmpbench tables: {Path(directory).name}"), report / "tables.pdf")


if __name__ == "__main__":
    try:
        pdf, pages, overfull = tables_pdf(Path(sys.argv[1] if len(sys.argv) > 1 else "results/paper"))
        print(f"{pdf}: {pages} pages" + (f"; {len(overfull)} overfull boxes" if overfull else ""))
    except CmpbenchError as err:
        print(f"cmpbench: error: {err}", file=sys.stderr)
        sys.exit(2)
