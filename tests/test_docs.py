"""The documentation: the site builds with warnings as errors and runs its gallery; every
link inside it resolves; every command and code block of README and the site runs; every
example in the API reference's docstrings runs.

Blocks are read by their fence: ``console`` blocks are commands (``$ `` lines, run in
order in one empty folder per page, each to exit 0), ``python`` blocks run in that
folder after the commands before them, a ``{code-block}`` with a ``:caption:`` is a file
written there. A command anywhere else (a ``text`` block shows output, or a command
another test runs) must be one of `NOT_RUN_HERE`, each with the test that covers it.
"""

from __future__ import annotations

import doctest
import html.parser
import importlib
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", *sorted(DOCS.glob("*.md")), *sorted(DOCS.glob("guide/*.md"))]
#: Command lines shown but not run by this file, and what runs them instead.
NOT_RUN_HERE = {
    r"python3 -m pip install (\.|\"\.\[\w+\]\")( +#.*)?$": "CI installs '.[test]', which "
    "holds every other extra, then runs the tests (.ci/run)",
    r"python3 -m pip install \"\.\[docs\]\" && python3 -m sphinx -W -b html docs "
    r"docs/_build/html$": "test_the_site_builds below",
    r"(\$ )?ppc-swarm view \S+( +#.*)?$": "tests/test_view.py serves it to Chromium",
    r"python3 -m pip install \"\.\[test\]\" && python3 -m pytest -q$": "this very run",
    r"python3 -m pip install \. && python3 -m engine validate paper --t-end 5$":
        "test_every_command_and_code_block_runs[README.md] runs its command",
    r"\$ ppc-swarm robustness sheet .* --scheduler tcp://HOST:8786 --out sheet10k$":
        "hours of runs for a cluster; tests/test_robustness.py runs a study on a local "
        "Dask cluster (test_a_study_on_a_dask_scheduler_is_the_study_here)",
}
COMMAND = re.compile(r"^(\$ )?(ppc-swarm|python3? )")


def blocks(path: Path) -> list[tuple[str, str, list[str]]]:
    """(fence info, caption, lines) of every fenced block of a Markdown file, in order."""
    out, lines = [], path.read_text(encoding="utf-8").splitlines()
    k = 0
    while k < len(lines):
        m = re.match(r"^(`{3,})(.*)$", lines[k])
        if not m:
            k += 1
            continue
        fence, info, body = m.group(1), m.group(2).strip(), []
        k += 1
        while not lines[k].startswith(fence):
            body.append(lines[k])
            k += 1
        caption = ""
        while body and body[0].startswith(":"):  # a MyST directive's options
            opt = body.pop(0)
            if opt.startswith(":caption:"):
                caption = opt.split(":", 2)[2].strip()
        out.append((info, caption, body))
        k += 1
    return out


def test_every_command_outside_a_console_block_is_run_elsewhere():
    for page in PAGES:
        for info, _, body in blocks(page):
            if info == "console" or info.startswith("{toctree"):
                continue
            for line in body:
                if COMMAND.match(line.strip()) and not any(
                        re.fullmatch(p, line.strip()) for p in NOT_RUN_HERE):
                    pytest.fail(f"{page.relative_to(ROOT)}: {line.strip()!r} is shown in a "
                                f"{info or 'bare'} block and run nowhere")


def test_readme_starts_with_the_two_set_up_commands():
    first = blocks(ROOT / "README.md")[0]
    assert first[0] == "" and len(first[2]) == 2, first
    assert first[2][1] == 'python3 -m pip install ".[test]" && python3 -m pytest -q'
    assert first[2][1].split("&& ", 1)[1] in (ROOT / ".ci/run").read_text()
    assert first[2][0].startswith("python3 -m pip install . && python3 -m engine validate paper")


def _page_ids() -> list[str]:
    return [str(p.relative_to(ROOT)) for p in PAGES
            if any(info in ("console", "python") for info, _, _ in blocks(p))]


@pytest.mark.parametrize("page", _page_ids())
def test_every_command_and_code_block_runs(page, tmp_path):
    path = ROOT / page
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}"
           f"{os.environ.get('PATH', '')}", "MPLBACKEND": "Agg"}
    ran = 0
    todo = blocks(path)
    if page == "README.md":  # the set-up block: what CI installs, then its command
        todo[0] = ("console", "", ["$ " + todo[0][2][0].split("&& ", 1)[1]])
    for info, caption, body in todo:
        if caption:
            (tmp_path / caption).write_text("\n".join(body) + "\n")
        elif info == "console":
            for line in body:
                if not line.startswith("$ "):
                    continue
                argv = shlex.split(line[2:])
                argv = [sys.executable if a in ("python", "python3") else a for a in argv]
                proc = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True,
                                      text=True, timeout=900)
                assert proc.returncode == 0, f"{page}: {line}\n{proc.stdout}\n{proc.stderr}"
                assert "Traceback" not in proc.stderr, f"{page}: {line}\n{proc.stderr}"
                ran += 1
        elif info == "python":
            code = "\n".join(body)
            proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                                  capture_output=True, text=True, timeout=900)
            assert proc.returncode == 0, f"{page}: python block\n{code}\n{proc.stderr}"
            ran += 1
    assert ran > 0


def _api_objects() -> list[str]:
    text = (DOCS / "api/index.md").read_text()
    names = []
    for _kind, name, members in re.findall(
            r"\.\. auto(function|class):: (\S+)(?:\n +:members: ([\w, ]+))?", text):
        names.append(name)
        names += [f"{name}.{m.strip()}" for m in members.split(",") if m.strip()]
    return names


def _resolve(dotted: str):
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


def test_every_example_in_the_api_reference_runs(tmp_path, monkeypatch):
    """The docstrings' ``>>>`` examples, in the order of the API page, in one folder."""
    monkeypatch.chdir(tmp_path)
    names = _api_objects()
    assert len(names) > 25
    finder, runner = doctest.DocTestFinder(recurse=False), doctest.DocTestRunner(
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    examples = 0
    for name in names:
        for test in finder.find(_resolve(name), name, globs={}):
            examples += len(test.examples)
            runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0
    assert examples >= 30


class _Links(html.parser.HTMLParser):
    """Every href and src of a page, and every id it defines."""

    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs) -> None:
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        for key in ("href", "src"):
            if a.get(key):
                self.links.append(a[key])


def _sources(folder: str, names: list[str]) -> set[str]:
    """What `shutil.copytree` leaves out of docs/: the build's outputs, and what the
    gallery's scripts wrote beside themselves."""
    here = Path(folder)
    if here == DOCS:
        return {x for x in names if x in ("_build", "auto_examples", "sg_execution_times.rst")}
    if here == DOCS / "examples":
        return {x for x in names if not (x.endswith(".py") or x == "GALLERY_HEADER.rst")}
    return set()


def test_the_site_builds(tmp_path):
    """``sphinx -W`` on a copy of docs/ (the gallery runs; nothing is written into the
    checkout), then every link inside the site resolves, anchors included."""
    pytest.importorskip("sphinx_gallery")
    src = tmp_path / "docs"
    shutil.copytree(DOCS, src, ignore=_sources)
    for extra in ("results",):  # the pages embed committed results (the paper's GIF)
        shutil.copytree(ROOT / extra, tmp_path / extra)
    out = tmp_path / "html"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html",
                           str(src), str(out)], capture_output=True, text=True, timeout=1800,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    took = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-6000:]
    print(f"\nthe site built in {took:.0f} s, gallery included")
    gallery = sorted((src / "auto_examples").glob("plot_*.rst"))
    assert len(gallery) >= 8
    images = {p.name.split("_")[3] for p in (src / "auto_examples/images").glob("sphx_glr_*.png")}
    assert len(images) >= 8, images  # every example embeds a figure
    pages = {p.relative_to(out).as_posix(): p for p in out.rglob("*.html")
             if not p.relative_to(out).as_posix().startswith("_static/")}  # the theme's own
    parsed = {}
    for rel, p in pages.items():
        parser = _Links()
        parser.feed(p.read_text(encoding="utf-8"))
        parsed[rel] = parser
    broken = []
    for rel, parser in parsed.items():
        for link in parser.links:
            if re.match(r"^[a-z]+:", link) or link.startswith("//"):
                continue  # outside the site
            target, _, anchor = link.partition("#")
            target = target.partition("?")[0]  # a stylesheet's cache-busting query
            where = (pages[rel].parent / target).resolve() if target else pages[rel]
            if not where.exists():
                broken.append(f"{rel}: {link}")
            elif anchor and where.suffix == ".html":
                ids = parsed[where.relative_to(out).as_posix()].ids
                if anchor not in ids:
                    broken.append(f"{rel}: {link} (no such anchor)")
    assert not broken, broken[:20]


def test_the_commands_page_names_every_built_in_scenario():
    from engine.config.loading import builtin_names

    row = next(line for line in (DOCS / "guide/commands.md").read_text().splitlines()
               if line.startswith("| `scenario list` |"))
    assert all(name in row for name in builtin_names()), row
