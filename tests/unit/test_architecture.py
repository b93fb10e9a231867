"""The import rules of docs/contracts.md: a pure core, an API without OpenCV."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CORE = REPO / "workers" / "pipeline"

FORBIDDEN_IMPORTS = {
    "sqlalchemy",
    "celery",
    "fastapi",
    "redis",
    "jobs",
    "simt_api",
    "simt",
    "httpx",
}
FORBIDDEN_CALLS = {
    ("cv2", "VideoCapture"),
    ("cv2", "VideoWriter"),
    ("cv2", "imread"),
    ("cv2", "imwrite"),
    ("av", "open"),
    ("np", "save"),
    ("np", "savetxt"),
    ("np", "savez"),
}


def _core_files() -> list[Path]:
    return sorted(CORE.rglob("*.py"))


@pytest.mark.parametrize("path", _core_files(), ids=lambda p: str(p.relative_to(CORE)))
def test_pipeline_core_is_pure(path: Path) -> None:
    tree = ast.parse(path.read_text(), filename=str(path))
    problems = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            problems += [a.name for a in node.names if a.name.split(".")[0] in FORBIDDEN_IMPORTS]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.split(".")[0] in FORBIDDEN_IMPORTS:
                problems.append(node.module)
        elif isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Name) and f.id == "open":
                problems.append("open()")
            if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
                if (f.value.id, f.attr) in FORBIDDEN_CALLS:
                    problems.append(f"{f.value.id}.{f.attr}()")
                if f.attr in {
                    "open",
                    "read_text",
                    "read_bytes",
                    "write_text",
                    "write_bytes",
                } and f.value.id not in {"np", "cv2"}:
                    problems.append(f"{f.value.id}.{f.attr}()")
    assert not problems, (
        f"{path.relative_to(REPO)} does I/O or imports outside the core: {problems}"
    )


def test_api_never_loads_opencv_or_the_pipeline() -> None:
    code = (
        "import sys, simt_api.main\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('cv2', 'av', 'jobs') or "
        "(m.startswith('pipeline') and m not in ('pipeline', 'pipeline.config', 'pipeline.errors'))]\n"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stdout + r.stderr


def test_uncalibrated_outputs_do_not_import_scipy_optimize() -> None:
    """The per-vehicle table reads events as `simt evaluate` does, without its 0.3 s import
    of scipy.optimize (the matching), which `simt process` would pay on every run."""
    code = (
        "import sys, pipeline.vehicles, pipeline.engine\n"
        "bad = [m for m in sys.modules if m.startswith('scipy.optimize')]\n"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stdout + r.stderr
