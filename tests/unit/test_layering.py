"""The layers of docs/architecture.md, checked from the source: who may import whom, and how big a unit may grow.

Order, bottom up: `fleet.core` (numpy and the standard library; numba only through
`fleet.core.kernels`), `fleet.wire`, `fleet.config`, `fleet.runtime`, the nodes
(`vessel_agent`, `world_sim`, `fleet.viewer`; none imports another), `fleet.tools`.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BELOW = {
    "fleet.core": {"fleet.core"},
    "fleet.wire": {"fleet.core", "fleet.wire"},
    "fleet.config": {"fleet.core", "fleet.config"},
    "fleet.runtime": {"fleet.core", "fleet.wire", "fleet.config", "fleet.runtime"},
    "vessel_agent": {"fleet.core", "fleet.wire", "fleet.config", "fleet.runtime", "vessel_agent"},
    "world_sim": {"fleet.core", "fleet.wire", "fleet.config", "fleet.runtime", "world_sim"},
    "fleet.viewer": {"fleet.core", "fleet.wire", "fleet.config", "fleet.runtime", "fleet.viewer"},
}
# the controller and the plant are numerical code too: they may use the core and themselves only
PURE = {
    "vessel_agent": ["control_set", "colregs", "cost", "cas", "drift", "escape", "formation", "groups", "lead", "pilot", "peers", "route", "subtarget", "terms", "turning"],
    "world_sim": ["environment", "obstacles", "plant", "world"],
}
CORE = ["fleet.core." + p.stem for p in (ROOT / "fleet" / "core").glob("*.py") if p.stem != "__init__"] + [
    f"{pkg}.{m}" for pkg, mods in PURE.items() for m in mods if (ROOT / pkg / f"{m}.py").exists()
]
MIDDLEWARE = ("zenoh", "rerun", "msgpack", "matplotlib", "cryptography")
SOURCES = sorted(p for d in ("fleet", "vessel_agent", "world_sim") for p in (ROOT / d).rglob("*.py"))
EVERY_PY = sorted(p for d in ("fleet", "vessel_agent", "world_sim", "tests", "benchmarks") for p in (ROOT / d).rglob("*.py"))


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_imports(path: Path) -> set[str]:
    """Every project module `path` imports, at any depth of the file (lazy imports count)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return {m for m in out if "." in m and m.split(".")[0] in ("fleet", "vessel_agent", "world_sim")}


def layer_of(module: str) -> str | None:
    for layer in sorted(BELOW, key=len, reverse=True):
        if module == layer or module.startswith(layer + "."):
            return layer
    return None


def allowed(importer: str, imported: str) -> bool:
    layer = layer_of(importer)
    if layer is None:  # fleet.tools may import anything
        return True
    if any(imported == b or imported.startswith(b + ".") for b in BELOW[layer]):
        pkg, _, leaf = importer.partition(".")
        if leaf in PURE.get(pkg, []):
            return imported.startswith("fleet.core") or imported.startswith(pkg + ".") and imported.split(".")[1] in PURE[pkg]
        return True
    return False


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_go_down_the_layers(path):
    me = module_name(path)
    bad = sorted(m for m in project_imports(path) if not allowed(me, m))
    assert not bad, f"{me} imports {bad} from above its layer"


def imported_by(modules: list[str], env_extra: dict[str, str]) -> set[str]:
    code = "import sys\n" + "".join(f"import {m}\n" for m in modules) + "print('\\n'.join(sorted(sys.modules)))"
    env = {"PATH": "/usr/bin:/bin"} | env_extra
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    return {m.split(".")[0] for m in out.stdout.split()}


def test_core_imports_no_middleware():
    top = imported_by(CORE, {})
    assert not top & set(MIDDLEWARE), top & set(MIDDLEWARE)


def test_core_runs_without_numba():
    top = imported_by(CORE, {"FLEET_NO_NUMBA": "1"})
    assert "numba" not in top
    assert not top & set(MIDDLEWARE)


# sizes a reader can hold in mind; the numba kernels are exempt: each is one compiled loop
# that must stay in one function for numba to fuse it (splitting costs a call per step)
MAX_MODULE, MAX_CLASS, MAX_FUNCTION = 500, 250, 80
EXEMPT = {ROOT / "fleet" / "core" / "kernels.py"}


def span(node: ast.AST) -> int:
    return node.end_lineno - node.lineno + 1


@pytest.mark.parametrize("path", EVERY_PY, ids=lambda p: str(p.relative_to(ROOT)))
def test_units_stay_small(path):
    if path in EXEMPT:
        return
    text = path.read_text()
    assert len(text.splitlines()) <= MAX_MODULE, f"{path.name}: {len(text.splitlines())} lines"
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ClassDef):
            assert span(node) <= MAX_CLASS, f"{path.name}: class {node.name} is {span(node)} lines"
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            assert span(node) <= MAX_FUNCTION, f"{path.name}: {node.name}() is {span(node)} lines"
