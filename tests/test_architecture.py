"""The house plan, checked: layers import downwards only (function-level imports included), no private
names cross modules, modules and functions stay small (CONTRIBUTING.md)."""

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "apt_design"

# bottom to top; a package may import only packages listed before it (and itself)
LAYERS = ["errors", "paper", "signals", "threads", "progress", "io", "laws", "models", "sim", "lssvm", "identify", "analysis", "synth", "export", "report",
          "stages", "recipe", "cli"]

# functions still over the limit, to be split; this list may only shrink
LONG_FUNCTIONS: set = set()
LONG_MODULES: set = set()


def _modules():
    for f in sorted(PKG.rglob("*.py")):
        yield f, ast.parse(f.read_text())


def _target(f: Path, node: ast.ImportFrom) -> list:
    parts = list(f.relative_to(PKG.parent).with_suffix("").parts)
    if f.name == "__init__.py":
        parts = parts[:-1]
    base = parts[:len(parts) - node.level] if node.level else []
    return base + (node.module.split(".") if node.module else [])


def _imports():
    for f, tree in _modules():
        pkg = f.relative_to(PKG).parts[0].removesuffix(".py")
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                t = _target(f, node) if node.level else node.module.split(".")
                if t and t[0] == "apt_design":
                    yield f, pkg, t, node
            elif isinstance(node, ast.Import):
                for a in node.names:
                    t = a.name.split(".")
                    if t[0] == "apt_design":
                        yield f, pkg, t, node


def test_every_package_has_a_layer():
    pkgs = {p.name.removesuffix(".py") for p in PKG.iterdir()
            if (p.is_dir() or p.suffix == ".py") and p.name != "__pycache__" and not p.name.startswith(".")}
    assert pkgs - {"__init__"} <= set(LAYERS), sorted(pkgs - set(LAYERS) - {"__init__"})


def test_layers_import_downwards_only():
    bad = []
    for f, pkg, t, node in _imports():
        if len(t) < 2 or pkg not in LAYERS or t[1] not in LAYERS:
            continue
        if LAYERS.index(t[1]) > LAYERS.index(pkg):
            bad.append(f"{f.relative_to(PKG)}:{node.lineno} imports {'.'.join(t)} ({pkg} is below {t[1]})")
    assert not bad, "\n".join(bad)


def test_no_private_name_crosses_a_module():
    bad = []
    for f, _, t, node in _imports():
        if isinstance(node, ast.ImportFrom):
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    bad.append(f"{f.relative_to(PKG)}:{node.lineno} imports {a.name} from {'.'.join(t)}")
    assert not bad, "\n".join(bad)


def test_modules_and_functions_stay_small():
    bad = []
    for f, tree in _modules():
        rel = str(f.relative_to(PKG))
        if f.read_text().count("\n") > 400 and rel not in LONG_MODULES:
            bad.append(f"{rel}: over 400 lines")
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if node.end_lineno - node.lineno + 1 > 80 and (rel, node.name) not in LONG_FUNCTIONS:
                    bad.append(f"{rel}: {node.name} is {node.end_lineno - node.lineno + 1} lines")
    assert not bad, "\n".join(bad)


def test_the_allowances_are_still_needed():
    # a split function leaves the list: the allowances only shrink
    lengths = {}
    for f, tree in _modules():
        rel = str(f.relative_to(PKG))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lengths[(rel, node.name)] = node.end_lineno - node.lineno + 1
    assert all(lengths.get(k, 0) > 80 for k in LONG_FUNCTIONS), [k for k in LONG_FUNCTIONS if lengths.get(k, 0) <= 80]
    assert all((PKG / m).read_text().count("\n") > 400 for m in LONG_MODULES)


def test_the_long_running_functions_limit_the_blas():
    # each runs for seconds to minutes on small dense problems, where OpenBLAS's spinning threads cost more than
    # they give (benchmarks/blas_threads.py); a refactor that moves the decorator off one is caught here
    from apt_design.identify.fsm import identify_fsm
    from apt_design.identify.gimbal import identify_gimbal
    from apt_design.identify.scheduled import fit_level_scheduled, select_level_scheduled
    from apt_design.lssvm.training import train_inverse
    from apt_design.sim.terminal import simulate_terminal
    from apt_design.synth.dk import dk_iteration
    from apt_design.synth.hinf import hinf
    from apt_design.recipe.trials import run_trial

    for f in (identify_fsm, identify_gimbal, fit_level_scheduled, select_level_scheduled, train_inverse,
              simulate_terminal, dk_iteration, hinf, run_trial):
        assert getattr(f, "blas_limited", False), f.__qualname__


def _module_graph():
    """module → the package's modules it imports (function-level imports included)."""
    names = {}
    for f, _ in _modules():
        parts = list(f.relative_to(PKG.parent).with_suffix("").parts)
        names[".".join(parts[:-1] if f.name == "__init__.py" else parts)] = f
    graph = {m: set() for m in names}
    for f, _, t, node in _imports():
        parts = list(f.relative_to(PKG.parent).with_suffix("").parts)
        me = ".".join(parts[:-1] if f.name == "__init__.py" else parts)
        extra = [a.name for a in node.names] if isinstance(node, ast.ImportFrom) else []
        for cand in [".".join(t)] + [".".join(t + [a]) for a in extra]:
            if cand in names and cand != me:
                graph[me].add(cand)
    return graph


def test_no_module_imports_itself_back():
    # stronger than the layer order: inside a package too, no cycle of modules, function-level imports included
    graph = _module_graph()
    state, cycle = {}, []

    def visit(m, path):
        state[m] = 1
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                cycle.append(" -> ".join(path[path.index(n):] + [n]))
            elif n not in state:
                visit(n, path + [n])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycle, "\n".join(cycle)
