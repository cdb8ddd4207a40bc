"""Input from a stranger is data, never code: no shipped module unpickles, evals or YAML-constructs what it
reads. The one pickle reader is the restricted SMPL unpickler (avatarpose_core/body/safe_pickle.py), whose
find_class resolves an allow-list only."""
from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("avatarpose_core", "avatarpose_ros")
#: (module or object name, attribute) calls that run code named by their input.
FORBIDDEN = {("pickle", "load"), ("pickle", "loads"), ("pickle", "Unpickler"), ("torch", "load"),
             ("yaml", "load"), ("yaml", "unsafe_load"), ("yaml", "full_load"), ("marshal", "loads"),
             ("dill", "load"), ("joblib", "load")}
RESTRICTED_UNPICKLER = Path("avatarpose_core/body/safe_pickle.py")


def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            func = node.func
            if isinstance(func, ast.Name):
                yield node, None, func.id
            elif isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name):
                yield node, func.value.id, func.attr


def test_no_module_unpickles_evals_or_constructs_objects_from_its_input():
    found = []
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            rel = path.relative_to(REPO)
            for node, owner, name in _calls(ast.parse(path.read_text(encoding="utf-8"), str(rel))):
                where = f"{rel}:{node.lineno}"
                if owner is None and name in ("eval", "exec"):
                    found.append(f"{where}: {name}()")
                elif (owner, name) in FORBIDDEN and not (rel == RESTRICTED_UNPICKLER and name == "Unpickler"):
                    found.append(f"{where}: {owner}.{name}()")
                elif (owner, name) == ("np", "load"):
                    pickles = [k for k in node.keywords if k.arg == "allow_pickle"]
                    if not pickles or not (isinstance(pickles[0].value, ast.Constant) and pickles[0].value.value is False):
                        found.append(f"{where}: np.load() without allow_pickle=False")
    assert not found, "\n".join(found)

