"""The one grammar of the ``rledctl`` subcommands (docs/cli.md), checked on their parsers.

The parser of every subcommand is built from :func:`rledctl.cli.main.build_parser` (nothing
is run) and walked: each rule of docs/cli.md is a function that returns the inconsistencies
it finds, one line each (``command --flag: what``), and a test per rule asserts that there
are none. :func:`inconsistencies` is all of them (the count a change of the CLI is judged by).
The cli package's sources are read for the printing rules (one number formatter, one table).
"""

from __future__ import annotations

import argparse
import ast
import re
from collections import defaultdict
from pathlib import Path

import pytest

from rledctl.cli.main import COMMANDS, build_parser

ROOT = Path(__file__).resolve().parents[1]
CLI_DIR = ROOT / "src" / "rledctl" / "cli"
CLI_DOC = ROOT / "docs" / "cli.md"

#: Where a scenario is meant: these commands take ``[SCENARIO | ROBOT ACTUATORS]``.
SCENARIO_COMMANDS = (
    "simulate",
    "check",
    "tune",
    "excite",
    "compare",
    "export",
    "identify",
    "bench",
)
#: The run's options a command that runs or analyses a scenario's loop takes (docs/cli.md).
RUN_OPTIONS = {
    "--ts": ("simulate", "check", "tune", "excite", "compare", "export"),
    "--duration": ("simulate", "check", "tune", "excite", "compare"),
    "--controller": ("simulate", "check", "excite", "export"),
    "--backend": ("simulate", "compare", "excite"),
}
#: The backends (rledctl.sim.run.BACKENDS, not imported by the CLI: --help loads no numerics).
BACKENDS = ("compiled", "python")
#: The metavars of units: an option's metavar says its unit, the help says it in brackets.
UNIT_METAVARS = {"S": "[s]", "HZ": "[Hz]", "A": "[A]", "V": "[V]"}


# ------------------------------------------------------------------ the parsers, walked


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


PARSERS = _subparsers(build_parser())


def _hidden(action: argparse.Action) -> bool:
    return action.help == argparse.SUPPRESS


def _visible(command: str) -> list[argparse.Action]:
    """The options and positionals ``rledctl COMMAND --help`` shows (not -h)."""
    return [
        a
        for a in PARSERS[command]._actions
        if not isinstance(a, argparse._HelpAction) and not _hidden(a)
    ]


def _options(command: str) -> list[argparse.Action]:
    return [a for a in _visible(command) if a.option_strings]


def _positionals(command: str) -> list[argparse.Action]:
    return [a for a in _visible(command) if not a.option_strings]


def _flag(action: argparse.Action) -> str:
    """The action's long option (its name in the grammar)."""
    longs = [s for s in action.option_strings if s.startswith("--")]
    return max(longs, key=len) if longs else action.option_strings[0]


def _valued(action: argparse.Action) -> bool:
    return action.nargs != 0 and not isinstance(action, argparse._VersionAction)


def _spec(action: argparse.Action) -> tuple:
    """What must agree wherever a flag name (or a positional's dest) appears."""
    kind = type(action).__name__
    type_ = getattr(action.type, "__name__", action.type)
    choices = tuple(action.choices) if action.choices is not None else None
    default = action.default if action.default is not argparse.SUPPRESS else "SUPPRESS"
    if isinstance(default, list):
        default = tuple(default)
    return (kind, action.dest, type_, choices, default, action.metavar, action.help)


# ------------------------------------------------------------------ the rules


def same_flag_same_meaning() -> list[str]:
    """A flag name (a positional's dest) shared by commands has one spec everywhere: its
    dest, type, choices, default, metavar and help wording."""
    found: list[str] = []
    by_name: dict[str, dict[tuple, list[str]]] = defaultdict(lambda: defaultdict(list))
    for command in PARSERS:
        for a in _visible(command):
            name = _flag(a) if a.option_strings else f"<{a.dest}>"
            spec = _spec(a)
            if not a.option_strings:  # a positional's nargs says whether it may be left out
                spec = spec[:4] + spec[5:]
            if name == "--out":  # its help says the command's default: out_is_a_directory
                spec = spec[:-1]
            by_name[name][spec].append(command)
    for name, specs in sorted(by_name.items()):
        if len(specs) > 1:
            groups = "; ".join(f"{'/'.join(cmds)}: {spec[2:]}" for spec, cmds in specs.items())
            found.append(f"{name}: {len(specs)} different specs ({groups})")
    return found


def dest_is_the_flag() -> list[str]:
    """Each visible option's dest is its name (``--noise-seed`` → ``noise_seed``)."""
    found = []
    for command in PARSERS:
        for a in _options(command):
            name = _flag(a).lstrip("-").replace("-", "_")
            if a.dest != name and a.dest not in ("help", "version"):
                found.append(f"{command} {_flag(a)}: dest {a.dest!r} (expected {name!r})")
    return found


def one_flag_per_meaning() -> list[str]:
    """No two flags mean one thing: one option name per dest across the commands, no two
    option names with the same help; an option and a positional of one dest (``--robot
    ROBOT`` and ``ROBOT``) spell their value alike (metavar and help)."""
    found = []
    flags_of_dest: dict[str, set[str]] = defaultdict(set)
    flags_of_help: dict[str, set[str]] = defaultdict(set)
    positional: dict[str, set[tuple]] = defaultdict(set)
    for command in PARSERS:
        for a in _options(command):
            flags_of_dest[a.dest].add(_flag(a))
            if a.help:
                flags_of_help[a.help].add(_flag(a))
        for a in _positionals(command):
            positional[a.dest].add((a.metavar, a.help))
    for dest, names in sorted(flags_of_dest.items()):
        if len(names) > 1:
            found.append(f"dest {dest!r} is reached by {sorted(names)}")
    for text, names in sorted(flags_of_help.items()):
        if len(names) > 1:
            found.append(f"{sorted(names)} share the help {text!r}")
    for command in PARSERS:
        for a in _options(command):
            for metavar, help_ in positional.get(a.dest, ()):
                if (a.metavar, a.help) != (metavar, help_):
                    found.append(
                        f"{command} {_flag(a)}: ({a.metavar}, {a.help!r}) but the positional "
                        f"<{a.dest}> is ({metavar}, {help_!r})"
                    )
    return found


def scenario_positionals() -> list[str]:
    """Wherever a scenario is meant, it is the positional ``[SCENARIO | ROBOT ACTUATORS]``
    (one spec: dest target, then actuators); no other positional or option names a scenario,
    except ``animate --scenario`` (its subject is a saved result, RESULT_DIR)."""
    found = []
    canonical = [_spec(a) for a in _positionals("simulate")]
    if [s[1] for s in canonical] != ["target", "actuators"]:
        found.append(f"simulate: positionals {[s[1] for s in canonical]}, not target actuators")
    for command in PARSERS:
        positionals = _positionals(command)
        specs = [_spec(a) for a in positionals]
        if command in SCENARIO_COMMANDS:
            if specs[: len(canonical)] != canonical or any(a.nargs != "?" for a in positionals[:2]):
                found.append(
                    f"{command}: positionals {[a.metavar or a.dest for a in positionals]} "
                    "are not simulate's [SCENARIO | ROBOT ACTUATORS]"
                )
            elif len(positionals) > 2:
                found.append(f"{command}: positionals after SCENARIO | ROBOT ACTUATORS")
        else:
            for a in positionals:
                if a.dest in ("target", "scenario") or "scenario" in (a.help or "").lower():
                    found.append(f"{command} <{a.metavar or a.dest}>: names a scenario")
        for a in _options(command):
            names_scenario = a.dest == "scenario" or "SCENARIO" in str(a.metavar or "")
            if names_scenario and not (positionals and positionals[0].dest == "result"):
                found.append(f"{command} {_flag(a)}: a scenario as an option")
    return found


def out_is_a_directory() -> list[str]:
    """``--out`` is always ``--out DIR``: a directory, never required, its default the one
    rule of docs/cli.md said in its help; no option defaults to the working directory."""
    found = []
    helps = {
        "creates": re.compile(r"^output directory \(default out/(\w+)/<[a-z ]+>\)$"),
        "adds": re.compile(r"^output directory \(default RESULT_DIR\)$"),
        "prints": re.compile(r"^also write the result into DIR \(default: nothing written\)$"),
    }
    for command in PARSERS:
        for a in _options(command):
            if a.default in (".", "./") or "current directory" in (a.help or ""):
                found.append(f"{command} {_flag(a)}: writes to the working directory by default")
            if _flag(a) != "--out":
                continue
            if a.metavar != "DIR" or a.type is not None or a.required or a.default is not None:
                found.append(
                    f"{command} --out: metavar {a.metavar}, type {a.type}, required "
                    f"{a.required}, default {a.default!r} (expected DIR, str, optional, None)"
                )
            match = [k for k, rx in helps.items() if rx.match(a.help or "")]
            if not match:
                found.append(f"{command} --out: help {a.help!r} states no default of the rule")
            elif match == ["creates"] and helps["creates"].match(a.help).group(1) != command:
                found.append(f"{command} --out: default not under out/{command}/")
    return found


def run_options_everywhere() -> list[str]:
    """The run's options (``--ts``, ``--duration``, ``--controller``, ``--backend``) in every
    command that runs or analyses a scenario's loop; ``--backend`` chooses among the
    backends, default compiled."""
    found = []
    for flag, commands in RUN_OPTIONS.items():
        for command in commands:
            if flag not in {_flag(a) for a in _options(command)}:
                found.append(f"{command}: no {flag}")
    for command in PARSERS:
        for a in _options(command):
            if _flag(a) == "--backend" and (
                tuple(a.choices or ()) != BACKENDS or a.default != "compiled"
            ):
                found.append(f"{command} --backend: choices {a.choices}, default {a.default!r}")
    return found


def seeds_have_one_meaning_each() -> list[str]:
    """A seed is named for what it seeds (``--noise-seed``, ``--sample-seed``,
    ``--check-seed``, ``--excitation-seed``): no visible bare ``--seed``, metavar N, an
    integer; and where a command has a seed, a bare ``--seed`` is refused naming it."""
    found = []
    for command in PARSERS:
        seeds = [a for a in _options(command) if _flag(a).endswith("-seed")]
        for a in _options(command):
            if _flag(a) == "--seed":
                found.append(f"{command} --seed: a bare seed")
        for a in seeds:
            if a.metavar != "N" or a.type is not int:
                found.append(f"{command} {_flag(a)}: metavar {a.metavar}, type {a.type}")
        hidden = [
            a for a in PARSERS[command]._actions if _hidden(a) and "--seed" in a.option_strings
        ]
        if seeds and not hidden:
            found.append(f"{command}: has {_flag(seeds[0])} but does not refuse --seed")
    return found


def metavars_say_the_unit() -> list[str]:
    """Every option that takes a value has a metavar (or choices); a unit's metavar (S
    seconds, HZ, A, V) goes with the unit in brackets in the help, and the other way round;
    every non-trivial default is stated in the help."""
    found = []
    for command in PARSERS:
        for a in _options(command):
            if not _valued(a) or a.dest == "debug":
                continue
            if a.metavar is None and a.choices is None:
                found.append(f"{command} {_flag(a)}: no metavar")
            help_ = a.help or ""
            for metavar, unit in UNIT_METAVARS.items():
                if (a.metavar == metavar) != (unit in help_):
                    found.append(f"{command} {_flag(a)}: metavar {a.metavar} with help {help_!r}")
            if a.default not in (None, False, [], argparse.SUPPRESS) and "default" not in help_:
                found.append(f"{command} {_flag(a)}: default {a.default!r} not in its help")
    return found


# ------------------------------------------------------------------ docs/cli.md

_COMMAND_HEADING = re.compile(r"^### `rledctl (\w+)`", re.M)
_GROUP_HEADING = re.compile(r"^### group `(\w+)`", re.M)
_ROW_FLAGS = re.compile(r"^\| *((?:`--[a-z0-9-]+[^`]*`(?:, )?)+) *\|", re.M)
_FLAG = re.compile(r"`(--[a-z0-9-]+)")


def _sections(text: str, heading: re.Pattern) -> dict[str, str]:
    """``{name: the text up to the next heading of level ≤ 3}``."""
    out = {}
    for m in heading.finditer(text):
        rest = text[m.end() :]
        end = re.search(r"^#{1,3} ", rest, re.M)
        out[m.group(1)] = rest[: end.start() if end else len(rest)]
    return out


def _table_flags(section: str) -> set[str]:
    return {f for cell in _ROW_FLAGS.findall(section) for f in _FLAG.findall(cell)}


def documented() -> tuple[dict[str, set[str]], set[tuple[str, str]]]:
    """docs/cli.md's flags per command (its table's and its groups') and its deprecated
    spellings ``(command, flag)``."""
    text = CLI_DOC.read_text() if CLI_DOC.is_file() else ""
    groups = {name: _table_flags(body) for name, body in _sections(text, _GROUP_HEADING).items()}
    flags = {}
    for name, body in _sections(text, _COMMAND_HEADING).items():
        m = re.search(r"^Groups: (.*)$", body, re.M)
        used = re.findall(r"`(\w+)`", m.group(1)) if m else []
        flags[name] = _table_flags(body).union(*(groups.get(g, {f"?{g}"}) for g in used))
    deprecated = set()
    dep = re.search(r"^## Deprecated spellings\n(.*?)(?=^## |\Z)", text, re.S | re.M)
    for row in re.findall(r"^\| *`rledctl (\w+) (--[a-z0-9-]+)", dep.group(1) if dep else "", re.M):
        deprecated.add(row)
    return flags, deprecated


def documented_both_ways() -> list[str]:
    """Every flag of every command is in docs/cli.md (its section or a group it names), and
    every flag there is in the parser; every hidden alias is listed as a deprecated spelling
    and every deprecated spelling is a hidden alias."""
    found = []
    flags, deprecated = documented()
    for command in PARSERS:
        have = {_flag(a) for a in _options(command)} - {"--debug"}
        doc = flags.get(command)
        if doc is None:
            found.append(f"{command}: no section ### `rledctl {command}` in docs/cli.md")
            continue
        for f in sorted(have - doc):
            found.append(f"{command} {f}: not in docs/cli.md")
        for f in sorted(doc - have):
            found.append(f"{command} {f}: in docs/cli.md, not in the parser")
        hidden = {
            (command, s)
            for a in PARSERS[command]._actions
            if _hidden(a) and a.dest != "debug"
            for s in a.option_strings
        }
        listed = {d for d in deprecated if d[0] == command}
        for c, f in sorted(hidden - listed):
            found.append(f"{c} {f}: a hidden alias not listed under Deprecated spellings")
        for c, f in sorted(listed - hidden):
            found.append(f"{c} {f}: listed as deprecated, not a hidden alias")
    for name in sorted(set(flags) - set(PARSERS)):
        found.append(f"docs/cli.md documents `rledctl {name}`, which does not exist")
    return found


# ------------------------------------------------------------------ printing, in the sources


def _sources() -> list[tuple[str, ast.AST]]:
    return [(p.name, ast.parse(p.read_text())) for p in sorted(CLI_DIR.glob("*.py"))]


def one_number_formatter() -> list[str]:
    """Numbers are printed by :func:`rledctl.formats.format_value`: no format spec in an
    f-string (``{x:.3g}``), no ``%`` or ``str.format`` formatting in the cli package."""
    found = []
    for name, tree in _sources():
        for node in ast.walk(tree):
            if isinstance(node, ast.FormattedValue) and node.format_spec is not None:
                found.append(f"{name}:{node.lineno}: a format spec in an f-string")
            elif (
                isinstance(node, ast.BinOp)
                and isinstance(node.op, ast.Mod)
                and isinstance(node.left, ast.Constant)
                and isinstance(node.left.value, str)
            ):
                found.append(f"{name}:{node.lineno}: %-formatting")
            elif (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr == "format"
                and isinstance(node.func.value, ast.Constant)
            ):
                found.append(f"{name}:{node.lineno}: str.format")
    return found


def one_table_format() -> list[str]:
    """Tables are printed by :func:`rledctl.cli.common.print_table` alone: no column padded
    by hand (``ljust``/``rjust``) outside it, no Markdown table."""
    found = []
    for name, tree in _sources():
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("ljust", "rjust", "center")
                and name != "common.py"
            ):
                found.append(f"{name}:{node.lineno}: a column padded by hand")
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                if "---|" in node.value or node.value.startswith("| "):
                    found.append(f"{name}:{node.lineno}: a Markdown table")
            if isinstance(node, ast.ImportFrom) and any(
                a.name.startswith("format_") and a.name != "format_value" for a in node.names
            ):
                names = [a.name for a in node.names if a.name.startswith("format_")]
                found.append(f"{name}:{node.lineno}: prints a table of {node.module} {names}")
    return found


RULES = (
    same_flag_same_meaning,
    dest_is_the_flag,
    one_flag_per_meaning,
    scenario_positionals,
    out_is_a_directory,
    run_options_everywhere,
    seeds_have_one_meaning_each,
    metavars_say_the_unit,
    documented_both_ways,
    one_number_formatter,
    one_table_format,
)


def inconsistencies() -> list[str]:
    """Every rule's findings, ``rule: finding``."""
    return [f"{rule.__name__}: {line}" for rule in RULES for line in rule()]


def test_every_subcommand_is_walked():
    assert set(PARSERS) == {c.name for c in COMMANDS} and len(PARSERS) == 14


@pytest.mark.parametrize("rule", RULES, ids=[r.__name__ for r in RULES])
def test_the_cli_follows_the_rule(rule):
    found = rule()
    assert not found, f"{len(found)} inconsistencies:\n" + "\n".join(found)


def test_the_cli_constants_are_the_api_s():
    """The numbers the CLI writes without importing them (``rledctl --help`` loads no
    numerics) are the API's."""
    from rledctl.cli.run_args import BACKENDS as CLI_BACKENDS
    from rledctl.cli.run_args import POINTS as CLI_POINTS
    from rledctl.sim.run import BACKENDS as API_BACKENDS
    from rledctl.studies.check import POINTS

    assert CLI_POINTS == POINTS and CLI_BACKENDS == API_BACKENDS == BACKENDS


def test_the_default_output_directory_is_out_command_name():
    from rledctl.cli.output_args import output_dir

    args = argparse.Namespace(out=None)
    assert output_dir(args, "tune", "ur10") == Path("out/tune/ur10")
    assert output_dir(argparse.Namespace(out="d"), "tune", "ur10") == Path("d")


def test_the_rules_catch_a_slip():
    """The walk is not vacuous: a parser with a second meaning of a flag, a file --out and a
    bare --seed is caught by the rules."""
    p = PARSERS["robots"]
    extra = [
        p.add_argument("--ts", type=float, metavar="S", help="another Ts [s]"),
        p.add_argument("--out", metavar="FILE", help="a file"),
        p.add_argument("--seed", type=int, metavar="N", help="a seed"),
    ]
    try:
        assert any("--ts" in f for f in same_flag_same_meaning())
        assert any("robots --out" in f for f in out_is_a_directory())
        assert any("robots --seed" in f for f in seeds_have_one_meaning_each())
        assert any("robots --ts: not in docs/cli.md" in f for f in documented_both_ways())
    finally:
        for a in extra:
            p._remove_action(a)
            for s in a.option_strings:
                p._option_string_actions.pop(s, None)


# ------------------------------------------------------------------ the old spellings


@pytest.mark.parametrize(
    ("argv", "dest", "value", "new"),
    [
        (["regressor", "two_link", "--samples", "7"], "check_samples", 7, "--check-samples N"),
        (["export", "--duration", "0.5"], "verify_duration", 0.5, "--verify-duration S"),
        (["bench", "--scenario", "s.yaml"], "scenario", "s.yaml", "bench SCENARIO --law"),
    ],
)
def test_a_deprecated_spelling_still_works_and_says_its_new_name(argv, dest, value, new, capsys):
    args = build_parser(argv[0]).parse_args(argv)
    assert getattr(args, dest) == value
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith("(docs/cli.md)"), err
    assert err[0].startswith(f"rledctl: note: {argv[-2]} is deprecated: use {new}"), err


def test_the_earlier_identify_form_still_reads_logs_then_the_scenario(tmp_path, capsys):
    from rledctl.cli.identify import _read_targets

    log = tmp_path / "train.csv"
    log.write_text("t\n")
    scenario = ROOT / "configs" / "two_link_paper.yaml"
    old = build_parser("identify").parse_args(["identify", str(log), str(scenario)])
    new = build_parser("identify").parse_args(["identify", str(scenario), "--log", str(log)])
    (sc_old, logs_old), (sc_new, logs_new) = _read_targets(old), _read_targets(new)
    assert sc_old.name == sc_new.name == "two_link_paper"
    assert logs_old == logs_new == [str(log)]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "identify LOG... SCENARIO is deprecated" in err[0], err


def test_init_without_out_writes_under_out_init_and_nowhere_else(tmp_path, monkeypatch, capsys):
    """Nothing written where it was not asked: the working directory gets out/init/<robot>/
    and nothing beside it."""
    from rledctl.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["init", "double_pendulum", "--json"]) == 0, capsys.readouterr().err
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    written = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.yaml"))
    assert written and all(p.startswith("out/init/double_pendulum/") for p in written), written
