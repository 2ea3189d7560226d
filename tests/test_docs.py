"""The generated reference pages cover the code: every parameter and every command.

The full Sphinx build (``make docs``, warnings as errors) is not run here; these tests
check the generators it uses, and that plain-text math in docstrings is made safe.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


@pytest.fixture(scope="module")
def gen():
    pytest.importorskip(
        "sphinx", reason="the docs extra is not installed (pip install -e '.[docs]')"
    )
    spec = importlib.util.spec_from_file_location(
        "magguide_docs", DOCS / "_ext" / "magguide_docs.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["magguide_docs"] = module
    spec.loader.exec_module(module)
    return module


def test_configuration_reference_lists_every_key_with_default_and_unit(gen):
    from magguide.params import Params

    text = "\n".join(gen.config_reference_lines())
    for section, field in Params.model_fields.items():
        assert f"[{section}]\n" in text
        for key in field.annotation.model_fields:
            assert f"* - ``{key}``" in text, f"{section}.{key} missing"
    assert "* - ``pole_area``\n     - ``float``\n     - ``0.001``\n     - m²" in text
    assert "- > 0, ≤ 2" in text  # remanence: gt=0, le=2.0
    # the unit, not the range after it (was "1e-9, 0.05" with the meaning cut before it)
    assert "``0.0005``\n     - m\n     - ≥ 1e-09, ≤ 0.05\n     - Bryson: allowed gap" in text


def test_cli_reference_lists_every_command_and_option(gen):
    from typer.main import get_command

    import magguide.cli as cli

    text = "\n".join(gen.cli_reference_lines())
    root = get_command(cli.app)

    def walk(cmd, path):
        for name, sub in getattr(cmd, "commands", {}).items():
            yield [*path, name], sub
            yield from walk(sub, [*path, name])

    for path, cmd in walk(root, ["magguide"]):
        assert "\n" + " ".join(path) + "\n" in "\n" + text
        for param in cmd.params:
            for opt in getattr(param, "opts", []):
                if opt.startswith("--"):
                    assert opt in text, f"{' '.join(path)} {opt} missing"


def test_docstring_math_is_escaped(gen):
    lines = ["the largest |a| of (2, *z.shape) and *peak*", "``|x|`` stays", "    >>> a | b"]
    gen.escape_docstring_lines(lines)
    assert lines == [
        r"the largest \|a\| of (2, \*z.shape) and *peak*",
        "``|x|`` stays",
        "    >>> a | b",
    ]


def test_computed_tables_match_the_code(gen):
    import magguide

    text = "\n".join(gen.linearisation_lines())
    assert f"{magguide.linearize().F0:.4g}" in text
    poles = "\n".join(gen.design_pole_lines())
    assert "28.60" in poles and "-54.22" in poles


@pytest.mark.slow
def test_sphinx_build_has_no_warnings(tmp_path):
    """What ``make docs`` runs: every page, the generated references and the API pages."""
    from sphinx.cmd.build import build_main

    warnings = tmp_path / "warnings.txt"
    code = build_main(
        [
            "-E",
            "-W",
            "--keep-going",
            "-q",
            "-w",
            str(warnings),
            "-b",
            "html",
            str(DOCS),
            str(tmp_path / "html"),
        ]
    )
    assert code == 0, warnings.read_text()
    assert (tmp_path / "html" / "configuration.html").stat().st_size > 20_000
    assert (tmp_path / "html" / "cli.html").stat().st_size > 10_000


def test_model_page_default_table_matches_the_code():
    """docs/model.md §7 states the defaults in the project's words; they are the code's."""
    import re

    from magguide import default_params

    text = (ROOT / "docs" / "model.md").read_text()
    section = text[text.index("## 7. Default parameters") :]
    rows = re.findall(r"^\| [^|]+ \| `([a-z_.]+)` \| ([^|]+) \|$", section, re.M)
    assert len(rows) >= 19
    p = default_params()
    for key, cell in rows:
        value = p
        for part in key.split("."):
            value = getattr(value, part)
        numbers = [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", cell)]
        expected = np.ravel(np.asarray(value, dtype=float))
        assert np.allclose(numbers[: expected.size], expected, rtol=1e-12), key


def test_no_file_cites_a_model_document_outside_the_repository():
    for folder in ("src", "docs"):
        for path in (ROOT / folder).rglob("*"):
            if path.suffix in {".py", ".md", ".rst", ".toml"}:
                assert "MODEL.md" not in path.read_text(), path
    assert "MODEL.md" not in (ROOT / "README.md").read_text()


def test_quoted_memory_refusal_is_the_code_s():
    """README and the getting-started page quote the refusal of a run too long for memory."""
    import inspect

    from magguide.validation import check_run_memory

    advice = inspect.signature(check_run_memory).parameters["advice"].default
    for path in (ROOT / "README.md", DOCS / "getting-started.md"):
        assert advice in " ".join(path.read_text().split()), path.name


# README.md and the user guide: what they cite must exist as written
USER_DOCS = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]


def _code_in_docs():
    """(file name, text) of every inline code span and fenced code line of the user docs."""
    import re

    for path in USER_DOCS:
        text = path.read_text()
        for block in re.findall(r"^```[^\n]*\n(.*?)^```", text, re.M | re.S):
            for line in block.splitlines():
                yield path.name, line
        prose = re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)
        for span in re.findall(r"``(.+?)``|`([^`]+?)`", prose, re.S):
            yield path.name, " ".join("".join(span).split())


def test_command_lines_in_the_docs_use_existing_commands_and_options():
    import re

    from typer.main import get_command

    import magguide.cli as cli

    root = get_command(cli.app)
    seen = set()
    for name, code in _code_in_docs():
        for match in re.finditer(r"\bmagguide((?: [\w\[\]<>.,|:/=…+'\"-]+)+)", code):
            words = match.group(1).split()
            cmd, path = root, ["magguide"]
            while words and words[0] in getattr(cmd, "commands", {}):
                cmd = cmd.commands[words.pop(0)]
                path.append(cmd.name)
            if hasattr(cmd, "commands") and words and words[0][0] not in "-[":
                subs = words[0].split("|")  # `magguide identify magnet|coil`
                assert all(s in cmd.commands for s in subs), f"{name}: {' '.join(path)} {subs}"
                continue
            opts = {o for p in cmd.params for o in (*p.opts, *getattr(p, "secondary_opts", []))}
            for opt in re.findall(r"(?<![\w-])--?[a-z][\w-]*", " ".join(words)):
                assert opt in opts | {"--help"}, f"{name}: {' '.join(path)} has no {opt}"
                seen.add((tuple(path), opt))
    assert len(seen) > 40  # the check sees the docs' options


def test_python_names_in_the_docs_exist():
    import importlib
    import re

    def resolve(name):
        parts = name.split(".")
        for i in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:i]))
            except ImportError:
                continue
            for part in parts[i:]:
                obj = getattr(obj, part)
            return obj

    names = {
        m
        for _, code in _code_in_docs()
        for m in re.findall(r"(?<![\w.])magguide(?:\.[A-Za-z_]\w*)+", code)
    }
    assert len(names) > 40
    for name in sorted(names):
        try:
            resolve(name)
        except AttributeError as e:
            raise AssertionError(f"{name} is cited but does not exist: {e}") from None


def test_configuration_keys_in_the_docs_exist():
    import re
    import typing

    from pydantic import BaseModel

    from magguide.params import Params

    def sections(model):
        found = {}
        for key, field in model.model_fields.items():
            args = (field.annotation, *typing.get_args(field.annotation))
            found[key] = next(
                (a for a in args if isinstance(a, type) and issubclass(a, BaseModel)), None
            )
        return found

    checked = 0
    for name, code in _code_in_docs():
        for key in re.findall(r"^\[?([a-z_]+(?:\.[a-z_*]+)+)\]?(?: = .*)?$", code):
            if key.split(".")[0] not in Params.model_fields:
                continue  # sweep keys (load.mass, rail_offset.…), module paths
            model = Params
            for part in key.split("."):
                keys = sections(model) if model else {}
                if part.endswith("*"):
                    assert any(k.startswith(part[:-1]) for k in keys), f"{name}: {key}"
                    break
                assert part in keys, f"{name}: no configuration key {key}"
                model = keys[part]
            checked += 1
    assert checked > 40
