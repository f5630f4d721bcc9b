"""sonic_rgc.curricula imports only the standard library, numpy, sonic_rgc.errors and sonic_rgc.seeding
(numpy only)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import sonic_rgc.curricula as curricula

PACKAGE_DIR = Path(curricula.__file__).parent
ALLOWED_THIRD_PARTY = {"numpy"}
ALLOWED_PROJECT = ("sonic_rgc.errors", "sonic_rgc.seeding", "sonic_rgc.curricula")


def test_importing_the_package_loads_neither_torch_nor_the_environments():
    code = (
        "import json, sys; import sonic_rgc.curricula; "
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('torch', 'gymnasium', "
        "'retro', 'rainbow', 'cv2') or m.startswith(('sonic_rgc.envs', 'sonic_rgc.train')))))"
    )
    root = PACKAGE_DIR.parent.parent
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root)
    assert json.loads(out.stdout) == []


def test_source_imports_only_stdlib_numpy_and_errors():
    for path in sorted(PACKAGE_DIR.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                assert node.level == 0, f"{path.name}: use absolute imports"
                modules = [node.module or ""]
            else:
                continue
            for module in modules:
                top = module.split(".")[0]
                if top == "sonic_rgc":
                    assert module.startswith(ALLOWED_PROJECT), f"{path.name} imports {module}"
                else:
                    allowed = top in sys.stdlib_module_names or top in ALLOWED_THIRD_PARTY
                    assert allowed, f"{path.name} imports {module}"
