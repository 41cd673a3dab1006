"""The house rules that keep the architecture visible (docs/architecture.md), checked on the
source with ``ast``: data flows decoders -> frames -> models/estimators -> replay, imports
inside the namespace are relative, errors are typed, modules and functions stay small."""
from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

from .conftest import ROOT

PACKAGES = ("models", "decoders", "replay")
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80


def sources():
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


@functools.cache
def parsed(path: Path) -> ast.Module:
    """A source file's syntax tree, parsed once for all the rules (read, never changed)."""
    return ast.parse(path.read_text())


def imported(path) -> set[str]:
    """Top-level targets of every import in a module, relative ones resolved (e.g. 'replay')."""
    depth = len(path.relative_to(ROOT).parts) - 1  # package depth below rigreplay
    out = set()
    for node in ast.walk(parsed(path)):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                mod = node.module or ""
                parts = mod.split(".")
                out.add(parts[1] if parts[0] == "rigreplay" and len(parts) > 1 else parts[0])
            else:
                base = list(path.relative_to(ROOT).parts[:-1])[: depth - (node.level - 1)]
                target = base + ((node.module or "").split(".") if node.module else [])
                out.add(target[0] if target else "rigreplay")
    return out


def test_the_import_reader_resolves_relative_imports():
    assert "models" in imported(ROOT / "decoders" / "errors.py")  # from ..models.errors import ...
    assert "replay" in imported(ROOT / "replay" / "commands" / "analyze.py")  # from ._log_args import ...


@pytest.mark.parametrize("pkg,forbidden", [("models", {"decoders", "replay", "rerun"}),
                                           ("decoders", {"replay", "rerun"})])
def test_the_data_flows_one_way(pkg, forbidden):
    bad = {str(p.relative_to(ROOT)): sorted(imported(p) & forbidden) for p in (ROOT / pkg).rglob("*.py")}
    assert {k: v for k, v in bad.items() if v} == {}


def test_decoders_take_only_the_error_root_from_the_models():
    bad = []
    for p in (ROOT / "decoders").rglob("*.py"):
        for node in ast.walk(parsed(p)):
            depth = len(p.relative_to(ROOT / "decoders").parts)  # decoders/x.py: 1; decoders/fast_can/x.py: 2
            if isinstance(node, ast.ImportFrom) and node.level == depth + 1 \
                    and (node.module or "").startswith("models") \
                    and node.module not in ("models.errors", "models.jit_cache"):
                bad.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.module}")
    assert bad == []


def test_imports_inside_the_namespace_are_relative():
    bad = []
    for p in sources():
        for node in ast.walk(parsed(p)):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("rigreplay"):
                bad.append(f"{p.relative_to(ROOT)}:{node.lineno}")
    assert bad == []


def test_errors_are_typed():
    """Package code raises the project's error families (models/errors.py), not bare builtins."""
    bad = []
    for p in sources():
        for node in ast.walk(parsed(p)):
            if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call) and isinstance(node.exc.func, ast.Name) \
                    and node.exc.func.id in {"ValueError", "RuntimeError", "TypeError", "KeyError", "Exception"}:
                bad.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.exc.func.id}")
    assert bad == []


def test_errors_have_one_root():
    from rigreplay.decoders.errors import DecodeError
    from rigreplay.models.errors import ArgumentError, ModelError, RigreplayError
    from rigreplay.replay.errors import OutputError, ReplayError

    for cls in (ArgumentError, ModelError, DecodeError, ReplayError, OutputError):
        assert issubclass(cls, RigreplayError)


def test_a_bad_model_argument_is_a_user_error(tire2, rig):
    import numpy as np

    from rigreplay.models.errors import ArgumentError
    from rigreplay.models.simulate import simulate
    from rigreplay.replay.errors import user_errors

    with pytest.raises(ArgumentError, match="t_end_s") as exc:
        simulate(tire2, rig, y0=np.zeros(6), t_end_s=-1.0)
    assert isinstance(exc.value, user_errors())


def test_modules_and_functions_stay_small():
    """No module over 400 lines; no function over 80 lines but the compiled (numba) kernels."""
    long = []
    for p in sources():
        src = p.read_text()
        if src.count("\n") > MAX_MODULE_LINES:
            long.append(f"{p.relative_to(ROOT)}: {src.count(chr(10))} lines")
        for node in ast.walk(parsed(p)):
            if isinstance(node, ast.FunctionDef) and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES \
                    and not any("jit" in ast.unparse(d) for d in node.decorator_list):
                long.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert long == []


def test_one_spelling_of_analyze():
    """One spelling (the commands' own, ``analyze``) in the code, the tests, the benches and the docs:
    no "analyse", "analysed", "analysing" (the noun's plural, "analyses", is the same in both)."""
    import re

    british = re.compile(r"\banaly(?:s(?:e|ed|ing|er)\b|ses(?= (?:a|the|every|what|logs|events)\b))", re.IGNORECASE)
    files = [p for d in (*PACKAGES, "tests", "bench", "docs") for p in (ROOT / d).rglob("*")
             if p.suffix in (".py", ".md") and "__pycache__" not in p.parts and p.name != Path(__file__).name]
    found = [f"{p.relative_to(ROOT)}:{i}" for p in [*files, ROOT / "README.md"]
             for i, line in enumerate(p.read_text().splitlines(), 1) if british.search(line)]
    assert found == []


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _module_level_imports(path: Path, names: set[str]) -> set[str]:
    """The project's modules a module imports when it is imported: its top-level imports (those
    under ``if TYPE_CHECKING:`` left out; imports inside functions run later, no cycle)."""
    here = _module_name(path).split(".")
    pkg = here if path.name == "__init__.py" else here[:-1]
    out = set()
    for node in parsed(path).body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        for sub in ([node] if isinstance(node, (ast.Import, ast.ImportFrom)) else
                    [n for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom))]
                    if isinstance(node, (ast.If, ast.Try)) else []):
            if isinstance(sub, ast.ImportFrom) and sub.level:  # relative: from the module's package up
                mod = ".".join(pkg[:len(pkg) - (sub.level - 1)] + ((sub.module or "").split(".") if sub.module else []))
                cands = [mod] + [f"{mod}.{a.name}" for a in sub.names]
            elif isinstance(sub, ast.ImportFrom):
                mod = (sub.module or "").removeprefix("rigreplay.")
                cands = [mod] + [f"{mod}.{a.name}" for a in sub.names]
            else:
                cands = [a.name.removeprefix("rigreplay.") for a in sub.names]
            out |= {c for c in cands if c in names}
    return out - {_module_name(path)}


def test_no_import_cycle_among_the_modules():
    """A cycle of module-level imports makes a module's import order matter (a name not yet
    defined when the cycle comes back): none, across the three packages."""
    paths = {_module_name(p): p for p in sources()}
    graph = {m: _module_level_imports(p, set(paths)) for m, p in paths.items()}
    assert "replay.analysis.oscillation" in graph["replay.analysis.growth_fit"]  # the reader reads

    def cycle_from(start):
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in graph[node]:
                if nxt == start:
                    return path + [start]
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, path + [nxt]))
        return None

    cycles = [c for c in map(cycle_from, sorted(graph)) if c]
    assert not cycles, " -> ".join(cycles[0])


# exceptions a module raises and catches itself, as control flow (never seen outside it)
PRIVATE_EXCEPTIONS = {"LayoutError", "Damaged", "Declined"}


def test_every_error_is_defined_in_its_packages_errors_module():
    """One exceptions module per package (models/errors.py, decoders/errors.py, replay/errors.py):
    a public class whose bases name an Error, Exception or Warning is defined there, nowhere else."""
    stray = []
    for p in sources():
        if p.name == "errors.py":
            continue
        for node in parsed(p).body:
            bases = [ast.unparse(b) for b in getattr(node, "bases", [])]
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_") \
                    and node.name not in PRIVATE_EXCEPTIONS \
                    and any(b.endswith(("Error", "Exception", "Warning")) for b in bases):
                stray.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert stray == []


def test_every_public_definition_says_what_it_is():
    """A docstring on every public class, function and method of the three packages (each
    command's ``add_arguments`` and ``run`` among them): what it is, its units, what it raises."""
    missing = []
    for p in sources():
        for node in parsed(p).body:
            defs = [node] if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) else []
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):  # a private class's methods: its own
                defs += [n for n in node.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
            missing += [f"{p.relative_to(ROOT)}:{d.lineno} {d.name}" for d in defs
                        if not d.name.startswith("_") and not ast.get_docstring(d)]
    assert missing == []


def test_no_log_format_is_known_by_its_suffix_outside_the_registry():
    """A log's format is looked up in ``decoders/formats.py`` and passed down (``LogFormat``): no
    other module compares a suffix with a log format's (``.csv`` is a table's too: decode's output),
    and every reader below ``open_log`` takes the format it found (``fmt=``)."""
    import inspect
    import re

    from rigreplay.decoders import can_frames, inventory, raw_log, recording, spans
    from rigreplay.decoders.formats import known_suffixes
    from rigreplay.replay.analysis import event_spans
    from rigreplay.replay.live import play

    logs = "|".join(re.escape(s) for s in known_suffixes() if s != ".csv")
    compared = re.compile(rf"suffix\w*(?:\(\))?(?:\.lower\(\))?\s*(?:==|!=)\s*[\"'](?:{logs})[\"']")
    found = [f"{p.relative_to(ROOT)}:{i}" for p in sources() if p.name != "formats.py"
             for i, line in enumerate(p.read_text().splitlines(), 1) if compared.search(line)]
    assert found == []
    readers = (recording.open_recording, recording.aligned_slices, spans.open_spans, inventory.inventory,
               raw_log.frame_batches, can_frames.iter_frames, can_frames.read_frames, event_spans.event_spans,
               play.log_messages)
    assert [f.__qualname__ for f in readers if "fmt" not in inspect.signature(f).parameters] == []
