"""Docs cite only what exists: every relative link of README.md and docs/*.md names a file of
the repository (and, with #anchor, an anchor of it), and every ``docs/<page>.md#<anchor>``
cited in the code exists. Decisions are cited by anchor, never by a bare number."""

import fnmatch
import os
import re
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
CODE_CITATION = re.compile(r"docs/([\w./-]+\.md)#([\w-]+)")


def _tracked(*patterns):
    done = subprocess.run(["git", "ls-files", *patterns], cwd=ROOT, capture_output=True, text=True, check=False)
    files = done.stdout.split()
    if not files:
        pytest.skip("not a git checkout")
    return files


def _slug(heading):
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _read(path):
    with open(path, encoding="utf-8", errors="replace") as handle:
        return handle.read()


def anchors(path):
    """Explicit <a id> anchors and heading slugs of a markdown file."""
    text = _read(path)
    found = set(re.findall(r'<a id="([\w-]+)"></a>', text))
    found |= {_slug(h) for h in re.findall(r"^#+ (.*)$", text, flags=re.M)}
    return found


def test_the_slug_rule_matches_githubs():
    assert _slug("7. The step — `controller.h`, `controller.cpp`") == "7-the-step--controllerh-controllercpp"
    assert _slug("Hatze guards: relative length and calcium") == "hatze-guards-relative-length-and-calcium"


def test_markdown_links_point_at_files_and_anchors_that_exist():
    problems = []
    for doc in _tracked("README.md", "CHANGELOG.md", "docs/*.md", "python/ephc/*/data/*/README.md"):
        folder = os.path.dirname(os.path.join(ROOT, doc))
        for target in LINK.findall(_read(os.path.join(ROOT, doc))):
            if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            full = os.path.normpath(os.path.join(folder, path)) if path else os.path.join(ROOT, doc)
            if not os.path.exists(full):
                problems.append(f"{doc}: link to missing {target}")
            elif anchor and full.endswith(".md") and anchor not in anchors(full):
                problems.append(f"{doc}: no anchor #{anchor} in {path or doc}")
    assert not problems, "\n".join(problems)


def test_code_citations_of_the_docs_exist():
    problems = []
    cache = {}
    for source in _tracked("*.py", "*.cpp", "*.h", "*.c", "*.in"):
        text = _read(os.path.join(ROOT, source))
        for page, anchor in CODE_CITATION.findall(text):
            full = os.path.join(ROOT, "docs", page)
            if not os.path.exists(full):
                problems.append(f"{source}: cites missing docs/{page}")
                continue
            if full not in cache:
                cache[full] = anchors(full)
            if anchor not in cache[full]:
                problems.append(f"{source}: cites docs/{page}#{anchor}, which has no such anchor")
    assert not problems, "\n".join(problems)


def test_decisions_are_cited_by_anchor_not_number():
    """A bare decision number (the letter D and one or two digits) in code or docs, outside the
    decisions page's table of former numbers, is a citation that the reader cannot follow."""
    bare = re.compile(r"(?<![\w/#.-])D\d{1,2}\b(?![\w-]|\.\d)")
    problems = []
    for source in _tracked("*.py", "*.cpp", "*.h", "*.c", "docs/*.md", "README.md"):
        if source in ("docs/decisions.md", "tests/test_docs_links.py"):
            continue
        for number, line in enumerate(_read(os.path.join(ROOT, source)).splitlines(), 1):
            if bare.search(line):
                problems.append(f"{source}:{number}: {line.strip()[:100]}")
    assert not problems, "\n".join(problems)


#: A path-like word: optional ../ steps, folders, a name (globs allowed, e.g. docs/benchmarks.*).
PATH_WORD = re.compile(r"(?<![\w/.:~$*-])((?:\.\./)*(?:[\w.+*-]+/)+[\w+*-][\w.+*-]*)(?![\w/(-])")
#: Files of the project's working area, outside the repository: a doc that names them points at
#: nothing a reader of the repository has (name the public source or a repository file instead).
OUTSIDE = ("PAPER.md", "SPEC.md", "STYLE.md", "kistemaker_family_parameters.md", "ehtm_arm_parameters.md")
#: docs/errors.md's "where" column names sources relative to these folders (scripts/error_catalogue.py).
ERRORS_BASES = ("python/ephc", "cpp")


def repository_index(tracked):
    """(files, folders, top-level names) of the tracked paths."""
    files, folders = set(tracked), set()
    for path in tracked:
        path = os.path.dirname(path)
        while path and path not in folders:
            folders.add(path)
            path = os.path.dirname(path)
    return files, folders, {p.split("/")[0] for p in tracked}


def missing_repository_paths(source, text, index):
    """(line, word) of each path in text that names a repository location that does not exist.

    A path counts when it starts with ``../``, ``shared/`` or a top-level entry of the repository
    (``docs/``, ``python/``, ...); it must then be a tracked file or folder (a glob: match one),
    relative to the repository root or to the source's folder. A bare name in OUTSIDE never exists.
    URLs are skipped. index: :func:`repository_index` of the tracked paths."""
    files, folders, top = index
    folder = os.path.dirname(source)
    bases = ["", folder] + (list(ERRORS_BASES) if source == "docs/errors.md" else [])
    text = re.sub(r"\w+://\S+", "", text)
    problems = []

    def exists(candidate):
        if "*" in candidate:
            return any(fnmatch.fnmatch(p, candidate) for p in files | folders)
        return candidate in files or candidate in folders

    for match in PATH_WORD.finditer(text):
        word = match.group(1).rstrip(".")
        first = word.split("/")[0]
        if first not in top and first not in ("..", "shared"):
            continue
        if not any(exists(os.path.normpath(os.path.join(base, word))) for base in bases):
            problems.append((text.count("\n", 0, match.start()) + 1, word))
    for name in OUTSIDE:
        for match in re.finditer(rf"(?<![\w/.-]){re.escape(name)}", text):
            problems.append((text.count("\n", 0, match.start()) + 1, name))
    return problems


def test_the_path_check_finds_missing_files():
    tracked = ["docs/equations.md", "python/ephc/validation/data/arm26/ATTRIBUTION.md", "README.md"]
    text = (
        "see docs/equations.md and ../python/ephc/validation/data/arm26/ATTRIBUTION.md,\n"
        "docs/equations.*, https://example.org/docs/none.md, output out/arm.k\n"
        "docs/missing.md and ../shared/data/README.md, the paper (PAPER.md)\n"
    )
    assert missing_repository_paths("docs/x.md", text, repository_index(tracked)) == [
        (3, "docs/missing.md"),
        (3, "../shared/data/README.md"),
        (3, "PAPER.md"),
    ]


def test_docs_and_code_name_only_repository_files_that_exist():
    tracked = _tracked()
    sources = [
        p
        for p in tracked
        if p == "README.md"
        or (p.startswith("docs/") and p.endswith(".md"))
        or (p.startswith("python/") and p.endswith((".py", ".md")))
    ]
    index = repository_index(tracked)
    problems = []
    for source in sources:
        for line, word in missing_repository_paths(source, _read(os.path.join(ROOT, source)), index):
            problems.append(f"{source}:{line}: names {word}, which is not in the repository")
    assert not problems, "\n".join(problems)
