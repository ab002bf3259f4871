"""Sphinx configuration of the pygait documentation.

Build: ``bash tools/build_docs.sh`` (``sphinx-build -W --keep-going``: every warning fails).
The tutorials in ``tutorials/`` are MyST text notebooks executed during the build (myst-nb).
"""

from __future__ import annotations

import os
import re
import textwrap
from importlib import metadata
from pathlib import Path

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

DOCS = Path(__file__).resolve().parent
REPO = DOCS.parent

# The reference trial (not part of the package): $PYGAIT_DATA or <repo>/../shared/data, as the
# tests look it up. The notebooks' kernels inherit this environment.
os.environ.setdefault("PYGAIT_DATA", str(REPO.parent / "shared" / "data"))

# -- project ---------------------------------------------------------------------------------
project = "pygait"
author = "the pygait developers"
copyright = "pygait developers (BSD-3-Clause)"  # noqa: A001 (Sphinx's name)
try:
    release = metadata.version("pygait")
except metadata.PackageNotFoundError:  # pragma: no cover - docs built without installing
    release = "unknown"
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_nb",  # includes myst_parser: Markdown pages and executed text notebooks
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "jupyter_execute", "**.ipynb_checkpoints", "README.md"]
templates_path: list[str] = []

# -- HTML --------------------------------------------------------------------------------------
html_theme = "alabaster"
html_static_path = ["_static"]
html_css_files = ["pygait.css"]
html_title = f"pygait {release}"
html_theme_options = {
    "description": "Predictive human gait simulation: Pinocchio plant, end-point MPC",
    "fixed_sidebar": True,
    "page_width": "1180px",
    "sidebar_width": "250px",
}
# MathJax is loaded by the reader's browser; the build itself needs no network.

# -- MyST / myst-nb ----------------------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
myst_dmath_double_inline = True

nb_execution_mode = "force"  # every build runs the tutorials
nb_execution_timeout = 600  # s per cell (the open-loop validation takes about a minute)
nb_execution_raise_on_error = True  # a failing cell fails the build
nb_execution_show_tb = True
nb_execution_in_temp = True  # outputs of the tutorials go to temporary folders
nb_merge_streams = True
nb_render_markdown_format = "myst"  # Markdown outputs (the tutorials' tables) as MyST

# Pages written by other parts of the project (docs/*.md that are not the site's own pages)
# are collected into the "Design notes" toctree of the index, so a new note never breaks the
# build for want of a toctree entry.
SITE_PAGES = {"index", "installation", "concepts", "cli"}
NOTES_MARKER = "design-notes-go-here"


def design_notes() -> list[str]:
    """Top-level Markdown pages of docs/ that are not the site's own pages, sorted."""
    return sorted(p.stem for p in DOCS.glob("*.md") if p.stem not in SITE_PAGES
                  and p.name != "README.md")


def _fill_index(app, docname: str, source: list[str]) -> None:
    if docname == root_doc:
        source[0] = source[0].replace(NOTES_MARKER, "\n".join(design_notes()))


def _reread_index(app, env, added, changed, removed) -> list[str]:
    """Re-read the index on every build: its toctree depends on which notes exist."""
    return [root_doc]


# -- autodoc / napoleon ------------------------------------------------------------------------
autodoc_default_options = {"members": True, "member-order": "bysource", "show-inheritance": True}
autodoc_typehints = "signature"
autodoc_class_signature = "mixed"
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_ivar = True  # "Attributes" as fields: no duplicates of the dataclass fields
napoleon_use_rtype = False

# Markdown-style notes ("Why this integrator" underlined with dashes) in module docstrings are
# not numpydoc sections; inside an autodoc directive a reST section title is an error, so such
# headings are shown as rubrics. Runs after napoleon (priority 500), which has already turned
# its own sections (Parameters, Returns, ...) into field lists.
_UNDERLINE = re.compile(r"^([-=~^\"'`#*+])\1{2,}\s*$")


def _headings_to_rubrics(app, what, name, obj, options, lines: list[str]) -> None:
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if (line.strip() and not line.startswith(" ") and _UNDERLINE.match(nxt)
                and len(nxt.strip()) >= len(line.strip())):
            out += [f".. rubric:: {line.strip()}", ""]
            i += 2
            continue
        out.append(line)
        i += 1
    lines[:] = out


# -- the CLI page: help text straight from the parser ----------------------------------------
HELP_WIDTH = "96"


def _subcommands() -> dict:
    import argparse

    from pygait.cli import _parser

    def children(parser) -> dict:
        for action in parser._actions:  # argparse keeps subparsers as an action
            if isinstance(action, argparse._SubParsersAction):
                return dict(action.choices)
        return {}

    parser = _parser()
    out = {"": parser}
    for name, sub in children(parser).items():
        out[name] = sub
        # a command group's actions (``pygait trial init``) by their two words
        out.update({f"{name} {action}": p for action, p in children(sub).items()})
    return out


class PygaitHelp(SphinxDirective):
    """``pygait-help [COMMAND [ACTION] | *others*]``: the output of ``pygait [COMMAND [ACTION]]
    --help``.

    ``*others*`` writes a rubric and the help of every subcommand not shown yet on the page,
    so that a new subcommand appears in the docs without an edit here.
    """

    optional_arguments = 1
    final_argument_whitespace = True  # "trial init": an action of a command group
    has_content = False

    def _block(self, text: str) -> nodes.literal_block:
        # descriptions given to a RawDescriptionHelpFormatter are not wrapped by argparse:
        # reflow their long unindented lines (usage, options and examples are left as they are)
        width = int(HELP_WIDTH)
        text = "\n".join(textwrap.fill(line, width) if len(line) > width and line[:1] != " "
                         else line for line in text.splitlines()) + "\n"
        block = nodes.literal_block(text, text)
        block["language"] = "text"
        return block

    def run(self) -> list[nodes.Node]:
        old = os.environ.get("COLUMNS")
        os.environ["COLUMNS"] = HELP_WIDTH
        try:
            commands = _subcommands()
            shown = self.env.temp_data.setdefault("pygait_help_shown", set())
            name = self.arguments[0] if self.arguments else ""
            if name == "*others*":
                out: list[nodes.Node] = []
                for other, parser in commands.items():
                    if other and other not in shown:
                        shown.add(other)
                        out += [nodes.rubric(text=f"pygait {other}"),
                                self._block(parser.format_help())]
                return out
            if name not in commands:
                raise self.error(f"pygait has no subcommand {name!r}; "
                                 f"known: {', '.join(c for c in commands if c)}")
            shown.add(name)
            return [self._block(commands[name].format_help())]
        finally:
            if old is None:
                os.environ.pop("COLUMNS", None)
            else:
                os.environ["COLUMNS"] = old


def setup(app):
    app.connect("source-read", _fill_index)
    app.connect("env-get-outdated", _reread_index)
    app.connect("autodoc-process-docstring", _headings_to_rubrics, priority=600)
    app.add_directive("pygait-help", PygaitHelp)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
