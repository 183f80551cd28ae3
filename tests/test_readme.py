"""The examples in the README and in docs/ still name what the code has.

Cheap, no training: every ```python block compiles, every name it imports exists, and every
call of an imported name, of its attribute (``Pipeline.load``) or of a method of a variable
whose class the block makes known (``pipe = Pipeline(...)``, ``art = train_artifact(...)``
annotated ``-> Artifact``; then ``pipe.fit_select``) names what exists and passes arguments
its signature accepts; every ``collar-screw ...`` command line in a code block or inline code
names commands and options of the real command tree (:data:`agents.cli.app`); every
``python benchmarks/NAME.py --option`` names a script and options its argument parser
declares. Running the examples is left to a person (the README's figures need training).
"""

from __future__ import annotations

import ast
import functools
import importlib
import inspect
import re
import shlex
import textwrap
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import typer

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("README.md", "docs/architecture.md", "docs/benchmark-notes.md")
#: A fenced block, also one indented in a list item (its indent, language, text).
FENCE = re.compile(r"^([ \t]*)```(\w*)\n(.*?)^\1```", re.S | re.M)
#: Where a shell line's command ends.
SEPARATORS = {"&&", "||", ";", "|"}


def _blocks(lang: str | None = None) -> list[tuple[str, str]]:
    """(``file:line``, text) of every fenced block (of language ``lang``, if given)."""
    found = []
    for name in DOCS:
        text = (ROOT / name).read_text()
        for match in FENCE.finditer(text):
            _indent, language, block = match.groups()
            if lang is None or language == lang:
                line = text.count("\n", 0, match.start()) + 2  # the block's first line
                found.append((f"{name}:{line}", textwrap.dedent(block)))
    return found


def _inline_code() -> list[tuple[str, str]]:
    """(``file:line``, text) of every inline code span outside fenced blocks."""
    found = []
    for name in DOCS:
        text = (ROOT / name).read_text()
        text = FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)  # keep line numbers
        for match in re.finditer(r"`([^`]+)`", text):
            line = text.count("\n", 0, match.start()) + 1
            found.append((f"{name}:{line}", " ".join(match.group(1).split())))
    return found


def _shell_commands(program: str) -> list[tuple[str, list[str]]]:
    """(``file:line``, arguments) of every call of ``program`` in code blocks and spans.

    Continuation lines are joined, comments dropped, and ``[--opt N]`` (optional parts
    of a usage line) read as ``--opt N``.
    """
    lines = []
    for where, block in _blocks():
        lines += [(where, line) for line in block.replace("\\\n", " ").splitlines()]
    lines += _inline_code()
    found = []
    for where, line in lines:
        try:
            tokens = shlex.split(line.replace("[", " ").replace("]", " "), comments=True)
        except ValueError:  # not shell (an unbalanced quote in prose or Python)
            continue
        for i, token in enumerate(tokens):
            if Path(token).name == program:
                rest = tokens[i + 1 :]
                end = next((j for j, t in enumerate(rest) if t in SEPARATORS), len(rest))
                if end:  # a bare "collar-screw" names the program, not a command
                    found.append((where, rest[:end]))
    return found


# --- python blocks -----------------------------------------------------------------------

PYTHON = _blocks("python")


def _resolve(module: str, name: str | None = None) -> Any:
    """The module, or its attribute ``name`` (a submodule if it is no attribute)."""
    obj = importlib.import_module(module)
    if name is None:
        return obj
    if not hasattr(obj, name):
        return importlib.import_module(f"{module}.{name}")
    return getattr(obj, name)


def _imported(tree: ast.Module) -> dict[str, Any]:
    """Every name the block binds by an import, resolved to its object."""
    names: dict[str, Any] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                module = _resolve(alias.name)
                if alias.asname:
                    names[alias.asname] = module
                else:
                    top = alias.name.split(".")[0]
                    names[top] = importlib.import_module(top)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0 and node.module, ast.unparse(node)
            for alias in node.names:
                names[alias.asname or alias.name] = _resolve(node.module, alias.name)
    return names


@dataclass(frozen=True)
class _Instance:
    """A variable the block bound to an instance of ``cls`` (a class called, or a call typed so)."""

    cls: type


def _returned(target: Any) -> _Instance | None:
    """What calling ``target`` gives, where its class or return annotation says."""
    if inspect.isclass(target):
        return _Instance(target)
    try:
        # a method of an instance is a partial (see _attribute): its function holds the hints
        hint = typing.get_type_hints(getattr(target, "func", target)).get("return")
    except (NameError, TypeError, AttributeError):  # annotations that do not resolve at run time
        return None
    return _Instance(hint) if inspect.isclass(hint) else None


def _attribute(owner: Any, attr: str, text: str) -> Any | None:
    """``owner.attr`` as the block uses it (None: not known here); missing names fail."""
    if not isinstance(owner, _Instance):
        assert hasattr(owner, attr), f"{text}: {owner!r} has no attribute {attr!r}"
        return getattr(owner, attr)
    cls = owner.cls
    static = inspect.getattr_static(cls, attr, None)
    if static is None:
        # an attribute set per instance (a dataclass field, or one an __init__ sets) is
        # not on the class; a method is
        if hasattr(cls, "__getattr__") or attr in getattr(cls, "__dataclass_fields__", {}):
            return None
        assert hasattr(cls, attr), f"{text}: {cls.__qualname__} has no attribute {attr!r}"
        return None
    if isinstance(static, property):
        return _returned(static.fget)
    value = getattr(cls, attr)
    if inspect.isfunction(static):
        return functools.partial(value, None)  # the instance fills ``self``
    return value


def _callee(func: ast.expr, names: dict[str, Any]) -> Any | None:
    """What an imported name, a variable of a known class or a chain of attributes denotes."""
    if isinstance(func, ast.Name):
        return names.get(func.id)
    if isinstance(func, ast.Attribute):
        owner = _callee(func.value, names)
        return None if owner is None else _attribute(owner, func.attr, ast.unparse(func))
    if isinstance(func, ast.Call):
        target = _callee(func.func, names)
        return None if target is None else _returned(target)
    return None


def _check_call(node: ast.Call, target: Any) -> str | None:
    """Why the call's arguments do not fit the target's signature (None: they do)."""
    if not callable(target) or isinstance(target, _Instance):
        return None
    if any(isinstance(a, ast.Starred) for a in node.args) or any(
        k.arg is None for k in node.keywords
    ):
        return None
    try:
        signature = inspect.signature(target)
    except (TypeError, ValueError):  # a builtin without one
        return None
    try:
        signature.bind_partial(*node.args, **{k.arg: k.value for k in node.keywords})
    except TypeError as error:
        return f"{ast.unparse(node)}: {error} (signature {signature})"
    return None


def test_the_docs_hold_python_examples():
    assert len(PYTHON) >= 5, PYTHON  # the extraction itself works


@pytest.mark.parametrize(("where", "source"), PYTHON, ids=[w for w, _ in PYTHON])
def test_python_example_compiles_and_its_imports_and_calls_exist(where, source):
    code = compile(source, where, "exec", ast.PyCF_ONLY_AST)
    names = _imported(code)
    # in the order Python runs them: a call where it starts, an assignment once its value is known
    steps = [n for n in ast.walk(code) if isinstance(n, ast.Call | ast.Assign)]
    steps.sort(
        key=lambda n: (
            (n.end_lineno, n.end_col_offset)
            if isinstance(n, ast.Assign)
            else (n.lineno, n.col_offset)
        )
    )
    for node in steps:
        if isinstance(node, ast.Call):
            problem = _check_call(node, _callee(node.func, names))
            if problem:
                pytest.fail(f"{where}: {problem}")
        elif len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            value = _callee(node.value.func, names) if isinstance(node.value, ast.Call) else None
            bound = None if value is None else _returned(value)
            names.pop(node.targets[0].id, None)
            if bound is not None:
                names[node.targets[0].id] = bound


def test_the_call_check_follows_a_variable_to_its_class():
    source = "from collar_gym.preprocessing import Pipeline\npipe = Pipeline()\npipe.{}(None)\n"
    test_python_example_compiles_and_its_imports_and_calls_exist("ok", source.format("fit_select"))
    with pytest.raises(AssertionError, match="Pipeline has no attribute 'fit_selekt'"):
        test_python_example_compiles_and_its_imports_and_calls_exist(
            "x", source.format("fit_selekt")
        )
    with pytest.raises(pytest.fail.Exception, match="too many positional"):
        test_python_example_compiles_and_its_imports_and_calls_exist(
            "x", source.replace("(None)", "(None, None, None)").format("fit_select")
        )


# --- collar-screw command lines ------------------------------------------------------------

COMMANDS = _shell_commands("collar-screw")


def _check_command(root: Any, args: list[str]) -> None:
    """Walk ``args`` down the command tree; raise AssertionError naming what is missing.

    Duck-typed (a group has ``commands``, a command ``params``): Typer vendors its Click.
    """
    command, path = root, ["collar-screw"]
    for token in args:
        if token.startswith("-"):
            option = token.split("=", 1)[0]
            known = {o for p in command.params for o in (*p.opts, *p.secondary_opts)}
            known.add("--help")
            assert option in known, f"{' '.join(path)} has no option {option}"
        elif hasattr(command, "commands"):
            assert token in command.commands, f"{' '.join(path)} has no command {token!r}"
            command = command.commands[token]
            path.append(token)
        # else: an argument or an option's value


@pytest.fixture(scope="module")
def command_tree() -> Any:
    from agents.cli import app

    return typer.main.get_command(app)


def test_the_docs_hold_command_lines():
    assert len(COMMANDS) >= 10, COMMANDS


@pytest.mark.parametrize(
    ("where", "args"), COMMANDS, ids=[f"{w} {' '.join(a[:4])}" for w, a in COMMANDS]
)
def test_command_line_names_real_commands_and_options(command_tree, where, args):
    try:
        _check_command(command_tree, args)
    except AssertionError as error:
        pytest.fail(f"{where}: collar-screw {' '.join(args)}: {error}")


def test_the_command_check_catches_a_wrong_option_and_command(command_tree):
    _check_command(command_tree, ["study", "--no-sync", "--out", "x"])
    with pytest.raises(AssertionError, match="no option --per-klass"):
        _check_command(command_tree, ["data", "plot", "PATH", "--per-klass", "2"])
    with pytest.raises(AssertionError, match="no command 'train'"):
        _check_command(command_tree, ["agents", "train", "--out", "rl"])


# --- python benchmarks/*.py lines ---------------------------------------------------------


def _benchmark_calls() -> list[tuple[str, str, list[str]]]:
    """(``file:line``, script, arguments) of every ``python benchmarks/NAME.py ...``."""
    calls = []
    for where, args in _shell_commands("python") + _shell_commands("python3"):
        if args and args[0].startswith("benchmarks/"):
            calls.append((where, args[0], args[1:]))
    return calls


def _declared_options(script: Path) -> set[str]:
    """The option strings of every ``add_argument`` call in the script."""
    options = {"-h", "--help"}
    for node in ast.walk(ast.parse(script.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "add_argument":
            options |= {
                a.value for a in node.args if isinstance(a, ast.Constant) and a.value[:1] == "-"
            }
    return options


BENCHMARKS = _benchmark_calls()


@pytest.mark.parametrize(
    ("where", "script", "args"), BENCHMARKS, ids=[f"{w} {s}" for w, s, _ in BENCHMARKS]
)
def test_benchmark_line_names_a_script_and_its_options(where, script, args):
    path = ROOT / script
    assert path.is_file(), f"{where}: no script {script}"
    declared = _declared_options(path)
    for token in args:
        if token.startswith("-"):
            assert token.split("=", 1)[0] in declared, f"{where}: {script} has no option {token}"


def test_the_new_users_example_has_the_settings_the_benchmark_runs():
    """The benchmark runs the README's new-user example (:mod:`agents.new_user`): the same
    environment, stride and steps, so the report's figure is the example's."""
    from agents import new_user

    ((where, block),) = [(w, b) for w, b in _blocks("python") if 'PPO("MultiInputPolicy"' in b]
    assert f"stride={new_user.STRIDE})" in block, where
    assert f".learn({new_user.TIMESTEPS:_})" in block, where
    assert 'gym.make("collar_gym:CollarScrewLine-v0"' in block, where
    assert 'test.reset(seed=i, options={"episode": i})' in block, where
