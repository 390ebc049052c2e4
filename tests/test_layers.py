"""The packages import each other in the layer order of jaxfsi/__init__.py, read from the
source (``ast``, nothing imported):

- reference, solid and fluid are the bottom: none imports another (the fluid and the solid
  meet only in the coupling; the references are independent of the solvers);
- coupling sits on fluid and solid; scenes and the host loops (simulate, hostloop) on coupling;
- io (host-side output) is imported by no solver layer (fluid, solid, coupling, reference);
- diff, sweep, the command line and the runners are the top: nothing below imports them
  (diff's batched starts use sweep's device placement).

Imports inside functions count as well as those at the top of a module.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "jaxfsi"

#: helpers every layer may use: errors, the masked scan, the compilation cache, the device
#: placement of a run's particles, the named parts of a step (profiles), the package root
BASE = {"jaxfsi", "errors", "scan", "compilation", "partition", "profiling"}
SOLVERS = {"fluid", "solid", "coupling", "reference"}
TOP = {"diff", "cli", "cli_sweep", "runner", "runner_coupled", "runner_fluid", "sweep"}

#: what each part may import besides itself and BASE
ALLOWED = {
    "jaxfsi": set(),
    "errors": set(),
    "scan": set(),
    "compilation": set(),
    "partition": set(),
    "profiling": set(),
    "reference": set(),
    "solid": set(),
    "fluid": set(),
    "coupling": {"fluid", "solid"},
    "io": {"fluid", "solid", "coupling", "reference"},
    "scenes": {"fluid", "solid", "coupling", "reference", "io"},
    "simulate": {"fluid", "solid", "coupling", "io", "hostloop", "simulate_slabs"},
    "simulate_slabs": {"fluid", "simulate", "hostloop"},
    "hostloop": {"fluid", "solid", "coupling", "io", "simulate"},
    "diff": {"fluid", "solid", "coupling", "reference", "io", "scenes", "simulate", "hostloop", "sweep"},
}


def _modules():
    """``(part, module name, path)`` of every module: part is the first component below
    ``jaxfsi`` (a sub-package or a top-level module)."""
    for path in sorted(ROOT.rglob("*.py")):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        yield (parts[1] if len(parts) > 1 and parts[1] != "__init__" else "jaxfsi"), name, path


def _exists(name: str) -> bool:
    p = ROOT.parent / Path(*name.split("."))
    return p.is_dir() or p.with_suffix(".py").is_file()


def imported(name: str, path: Path) -> set[str]:
    """The jaxfsi modules that module ``name`` (at ``path``) imports."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "jaxfsi"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "jaxfsi":
                continue
            subs = {f"{target}.{a.name}" for a in node.names if _exists(f"{target}.{a.name}")}
            out |= subs or {target}
    return out


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "jaxfsi"


def _violations():
    bad = []
    for part, name, path in _modules():
        if part in TOP - {"diff"}:  # cli and the runners may import anything
            continue
        allowed = ALLOWED.get(part)
        assert allowed is not None, f"{name}: add the layer of {part!r} to ALLOWED in tests/test_layers.py"
        for target in sorted(imported(name, path)):
            other = _part(target)
            if other == part or other in BASE or other in allowed:
                continue
            bad.append(f"{name} imports {target}")
    return bad


def test_every_part_has_a_layer():
    parts = {part for part, _, _ in _modules()}
    assert parts <= set(ALLOWED) | TOP, sorted(parts - set(ALLOWED) - TOP)


def test_layer_order():
    assert _violations() == []


@pytest.mark.parametrize("layer", sorted(SOLVERS))
def test_no_solver_layer_imports_io(layer):
    offenders = [
        f"{name} imports {t}"
        for part, name, path in _modules()
        if part == layer
        for t in imported(name, path)
        if _part(t) == "io"
    ]
    assert offenders == []


def test_the_parser_resolves_relative_imports(tmp_path):
    """``from ..io.progress import X`` and ``from .. import solid`` name the modules."""
    path = ROOT / "fluid" / "flow.py"
    tree = imported("jaxfsi.fluid.flow", path)
    assert all(t.startswith("jaxfsi.") for t in tree)
    fake = tmp_path / "flow.py"
    fake.write_text("from ..io.progress import Progress\nfrom .. import solid as so\n")
    assert imported("jaxfsi.fluid.flow", fake) == {"jaxfsi.io.progress", "jaxfsi.solid"}
