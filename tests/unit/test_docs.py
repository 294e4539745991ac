"""The docs stand alone: nothing points at design documents outside the repository, and
every `docs/*.md` path, relative link, anchor and quoted section named in code and docs
exists (docs/spec.md, docs/paper-notes.md, docs/architecture.md replaced the outside ones)."""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# Spelled in pieces so that this file does not match itself.
FORBIDDEN = [
    re.compile(r"\b" + "SPEC" + r"\.md"),
    re.compile(r"\b" + "NOTES" + r"\.md"),
    re.compile(r"\b" + "ARCHITECTURE" + r"\.md"),
    re.compile(r"\bthe " + "brief" + r"\b", re.IGNORECASE),
    re.compile(r"\bproject " + "card" + r"\b", re.IGNORECASE),
    re.compile(r"\bthe shared " + "folder" + r"\b", re.IGNORECASE),
]
DOC_PATH = re.compile(r"\bdocs/([\w.-]+\.md)\b")
# docs/<name>.md, "Section" | docs/<name>.md ("Section") | docs/<name>.md "Section"
QUOTED_SECTION = re.compile(r"\bdocs/([\w.-]+\.md)(?:,\s*|\s+\(|\s+)\\?\"([^\"\\\n]+)\\?\"")
MD_LINK = re.compile(r"\]\(([^)\s]+)\)")
SKIP_DIRS = {".git", ".venv", "runs", "node_modules", "__pycache__", ".pytest_cache"}


def tracked_files() -> list[Path]:
    """Every file git tracks (or, outside a checkout, every file but caches and runs)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
        files = [ROOT / name for name in out.decode().split("\0") if name]
    except (OSError, subprocess.CalledProcessError):
        files = [p for p in ROOT.rglob("*") if p.is_file() and not SKIP_DIRS & set(p.relative_to(ROOT).parts)]
    return [p for p in files if p.is_file()]


def text_files() -> dict[Path, str]:
    texts = {}
    for path in tracked_files():
        data = path.read_bytes()
        if b"\0" in data:
            continue
        try:
            texts[path] = data.decode("utf-8")
        except UnicodeDecodeError:
            continue
    return texts


TEXTS = text_files()


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def headings(doc: Path) -> list[str]:
    body = re.sub(r"^```.*?^```", "", doc.read_text(), flags=re.S | re.M)  # not inside code blocks
    return [m.group(1).strip() for m in re.finditer(r"^#{1,6}\s+(.+)$", body, flags=re.M)]


def plain(heading: str) -> str:
    return heading.replace("`", "").strip().lower()


def test_text_files_were_found():
    assert any(p.name == "README.md" for p in TEXTS) and any(p.suffix == ".py" for p in TEXTS)


@pytest.mark.parametrize("pattern", FORBIDDEN, ids=lambda p: p.pattern)
def test_no_reference_to_outside_design_documents(pattern):
    hits = [
        f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)}"
        for path, text in TEXTS.items()
        for m in pattern.finditer(text)
    ]
    assert not hits, "point at docs/spec.md, docs/paper-notes.md or docs/architecture.md instead:\n" + "\n".join(hits)


def test_every_docs_path_exists():
    missing = sorted(
        {
            f"{path.relative_to(ROOT)}: docs/{m.group(1)}"
            for path, text in TEXTS.items()
            for m in DOC_PATH.finditer(text)
            if not (ROOT / "docs" / m.group(1)).is_file()
        }
    )
    assert not missing, "\n".join(missing)


def test_every_quoted_section_exists():
    """`docs/<name>.md, "Section"` names the start of a heading of that document."""
    wrong = []
    for path, text in TEXTS.items():
        for m in QUOTED_SECTION.finditer(text):
            doc = ROOT / "docs" / m.group(1)
            if doc.is_file() and not any(plain(h).startswith(m.group(2).strip().lower()) for h in headings(doc)):
                wrong.append(f"{path.relative_to(ROOT)}: docs/{m.group(1)} has no section {m.group(2)!r}")
    assert not wrong, "\n".join(wrong)


def test_links_between_docs_resolve():
    """Relative links in docs/*.md and README.md point at files, and anchors at headings."""
    wrong = []
    sources = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
    for source in sources:
        body = re.sub(r"^```.*?^```", "", source.read_text(), flags=re.S | re.M)
        for m in MD_LINK.finditer(body):
            target = m.group(1)
            if re.match(r"[a-z]+:", target):
                continue  # http:, https:, mailto:
            file_part, _, anchor = target.partition("#")
            doc = source if not file_part else (source.parent / file_part)
            if not doc.exists():
                wrong.append(f"{source.relative_to(ROOT)}: {target}: no such file")
            elif anchor and doc.suffix == ".md" and anchor not in {slug(h) for h in headings(doc)}:
                wrong.append(f"{source.relative_to(ROOT)}: {target}: no such heading")
    assert not wrong, "\n".join(wrong)
