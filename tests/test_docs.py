"""The documentation holds: every relative link and anchor in README.md, CHANGELOG.md, docs/ and
research/ resolves, and so does every ``docs/...md#anchor`` or ``research/...`` path cited in the
code; the snippet of docs/usage.md runs.  Anchors are GitHub's: the heading lowercased, every
character but letters, digits, spaces, hyphens and underscores dropped, spaces made hyphens."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md")),
         *sorted((ROOT / "research").rglob("*.md"))]
CODE = [*sorted((ROOT / "squirm").rglob("*.py")), *sorted((ROOT / "tests").glob("*.py")),
        *sorted((ROOT / "benchmarks").glob("*.py"))]


def slug(heading: str) -> str:
    s = heading.strip().lower()
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    in_code = False
    for line in page.read_text().splitlines():
        if line.startswith("```"):
            in_code = not in_code
        if in_code or not line.startswith("#"):
            continue
        s = slug(line.lstrip("#"))
        n = seen.get(s, 0)
        out.add(s if n == 0 else f"{s}-{n}")
        seen[s] = n + 1
    return out


def check(target: str, base: Path) -> str | None:
    path, _, anchor = target.partition("#")
    dest = (base / path).resolve() if path else None
    if dest is not None and not dest.exists():
        return f"{target}: no such file"
    page = dest if dest is not None else None
    if anchor and page is not None and page.suffix == ".md" and anchor not in anchors(page):
        return f"{target}: no heading #{anchor} in {page.name}"
    return None


LINK = re.compile(r"\]\(([^)\s]+)\)")


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_anchor_of_the_page_resolves(page):
    bad = []
    for target in LINK.findall(page.read_text()):
        if re.match(r"[a-z]+:", target):
            continue  # http(s), mailto
        if target.startswith("#"):
            if target[1:] not in anchors(page):
                bad.append(f"{target}: no such heading")
            continue
        if why := check(target, page.parent):
            bad.append(why)
    assert not bad, bad


CITED = re.compile(r"((?:docs|research)/\w[\w./-]*\.(?:md|py|json|png|csv|toml)(?:#[\w-]+)?)")


def test_every_page_cited_in_the_code_resolves():
    bad = []
    for f in CODE:
        for target in CITED.findall(f.read_text()):
            if why := check(target, ROOT):
                bad.append(f"{f.relative_to(ROOT)}: {why}")
    assert not bad, bad


def test_the_checker_finds_a_broken_link_and_a_broken_anchor(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# A title, with (punctuation)\n\n## Choosing the grid (`--grid auto`)\n")
    assert anchors(page) == {"a-title-with-punctuation", "choosing-the-grid---grid-auto"}
    assert check("p.md#nope", tmp_path) and check("q.md", tmp_path)
    assert check("p.md#choosing-the-grid---grid-auto", tmp_path) is None


def test_nothing_points_outside_the_repository():
    outside = "../" + "shared"  # the workplace's folder beside a checkout, which a clone does not have
    hits = [f"{f.relative_to(ROOT)}" for f in CODE + PAGES[:2] + sorted((ROOT / "docs").glob("*.md"))
            if outside in f.read_text()]
    assert not hits, hits


def test_the_reading_snippet_of_the_usage_page_runs(tmp_path, monkeypatch):
    """docs/usage.md#reading-runs-in-python, run on a fresh 2-step run in place of `make run`'s."""
    from squirm.cli import main

    text = (ROOT / "docs" / "usage.md").read_text()
    code = text.split("## Reading runs in Python", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    assert main(["run", "single", "--grid", "40", "--steps", "2", "--out", "outputs/single.h5", "--quiet"]) == 0
    ns: dict = {}
    exec(compile(code, "docs/usage.md", "exec"), ns)
    run = ns["run"]
    assert run.steps == 2 and run.velocity.shape == (2, 1, 2) and run.position.shape == (3, 1, 2)
    assert run.eta_app is None and run.parameters["scene"] == "single"
    assert ns["speed"].mean() == pytest.approx(0.5, rel=0.05)  # alpha/2, within the coarse grid's error
    dt = float(run.parameters["dt"])
    assert abs(ns["drift"] - dt * run.velocity.sum(axis=0)).max() < 1e-12  # x_K - x_0 = dt sum_k v_k
