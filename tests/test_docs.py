"""The docs a newcomer reads first point at what is there.

The committed Markdown (README, docs/, benchmarks/results/) links only files that are committed.

A report written by ``distsph analyze`` or ``distsph study`` links its figures; where a figure was left
out of the commit (for size) the link must say so rather than show a broken image in the repository's
web view or in an editor's preview. README's Layout names every top-level module and subpackage, and
each subpackage's docstring names its modules.
"""

import re
import subprocess

import pytest

from conftest import ROOT

LINK = re.compile(r"\]\(([^)\s#]+)(?:#[^)\s]*)?\)")


def _markdown_files():
    listed = subprocess.run(["git", "ls-files", "*.md"], cwd=ROOT, capture_output=True, text=True)
    if listed.returncode:
        pytest.skip("not a git checkout")
    return [ROOT / name for name in listed.stdout.split()]


def test_every_relative_link_in_the_markdown_resolves():
    broken = []
    for path in _markdown_files():
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for target in LINK.findall(line):
                if "://" in target or target.startswith("mailto:"):
                    continue
                if not (path.parent / target).exists():
                    broken.append(f"{path.relative_to(ROOT)}:{n}: {target}")
    assert not broken, f"{len(broken)} broken links, e.g. " + "; ".join(broken[:5])


def test_the_readme_layout_names_every_module():
    """README's Layout is where a newcomer looks for a module: each one of the package is named there."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    layout = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    modules = sorted(p.name for p in (ROOT / "distsph").glob("*.py")
                     if p.name != "__init__.py")  # a subpackage's modules: its docstring (below)
    missing = [name for name in modules if f"`{name}`" not in layout]
    folders = sorted(f"distsph/{p.parent.name}/" for p in (ROOT / "distsph").glob("*/__init__.py"))
    missing += [name for name in folders if f"`{name}`" not in layout]
    assert not missing, f"README's Layout does not name {', '.join(missing)}"


@pytest.mark.parametrize("package", sorted(p.parent.name for p in (ROOT / "distsph").glob("*/__init__.py")))
def test_each_subpackage_docstring_names_its_modules(package):
    import ast

    folder = ROOT / "distsph" / package
    doc = ast.get_docstring(ast.parse((folder / "__init__.py").read_text(encoding="utf-8"))) or ""
    forms = ("``{0}``", "``{0}.py``", "`{0}.py`", ".{0}`")  # ``layout``, ``vtk.py``, :mod:`distsph.analysis.wave`
    missing = [p.stem for p in sorted(folder.glob("*.py"))
               if p.name != "__init__.py" and not any(form.format(p.stem) in doc for form in forms)]
    assert not missing, f"distsph/{package}/__init__.py's docstring does not name {', '.join(missing)}"
