"""Help for a user: what the tool does, exit codes, one-line purpose, examples and defaults for
every command; the shipped .mlx scripts say what they need and still load; run-mlx --quiet."""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import textwrap
import xml.parsers.expat
from pathlib import Path

import pytest

from lazyrig.cli.main import HelpFormatter, build_parser, main
from lazyrig.sample import write_sample

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = REPO / "mlx_scripts"


def subcommands(parser: argparse.ArgumentParser, prefix: str = "") -> dict[str, tuple[argparse.ArgumentParser, str]]:
    """Every (nested) sub-command: name -> (its parser, its one-line help)."""
    out = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            for name, sub in action.choices.items():
                out[prefix + name] = (sub, helps.get(name) or "")
                out.update(subcommands(sub, prefix + name + " "))
    return out


def test_top_level_help_says_what_the_tool_does_and_the_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "wires" not in text
    assert "no skeleton" in text and "glTF" in text and "FBX" in text
    assert "exit codes:" in text
    for code in ("0", "1", "2", "3"):
        assert re.search(rf"^\s+{code}\s+\S", text, re.M), code
    assert "lazyrig rig body.obj walk.bvh" in text


COMMANDS = ("sample", "inspect-motion", "prepare", "inspect-mesh", "rig", "filters", "run-mlx", "batch",
            "report", "report diff")


def test_every_command_has_a_purpose_and_an_example():
    subs = subcommands(build_parser())
    assert set(COMMANDS) <= set(subs), sorted(subs)
    for name in COMMANDS:
        sub, purpose = subs[name]
        assert purpose and "\n" not in purpose and len(purpose) < 100, (name, purpose)
        assert sub.epilog and "example" in sub.epilog and "lazyrig " in sub.epilog, name
        # argparse's, or lazyrig.cli.main's with its width looked up late (the same text:
        # tests/test_start_cost_lazy.py compares them)
        assert sub.formatter_class in (argparse.RawDescriptionHelpFormatter, HelpFormatter), name


def test_every_option_has_help_and_states_its_default():
    for name, (sub, _) in subcommands(build_parser()).items():
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            assert action.help, (name, action.dest)
            flags = isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction))
            has_default = action.default not in (None, False, [], argparse.SUPPRESS) and not flags
            if action.option_strings and has_default:
                assert "default" in action.help, (name, action.option_strings, action.help)


def test_rig_help_states_the_several_motions_rule(capsys):
    with pytest.raises(SystemExit):
        main(["rig", "--help"])
    text = capsys.readouterr().out
    for words in ("--in-place", "--root-motion", "--frames", "--fps", "--bind-pose-only", "--motion",
                  "fitted from the FIRST motion", "same joint"):
        assert words in text, words


def leading_comment(path: Path) -> str:
    """The XML comment right after the DOCTYPE of an .mlx file ('' when there is none)."""
    comments: list[str] = []
    seen_element = []
    parser = xml.parsers.expat.ParserCreate()
    parser.CommentHandler = lambda text: comments.append(text) if not seen_element else None
    parser.StartElementHandler = lambda name, attrs: seen_element.append(name)
    parser.Parse(path.read_bytes(), True)
    return comments[0] if comments else ""


@pytest.mark.parametrize("name", ["clean_and_decimate.mlx", "inspect_candidates.mlx", "rig.mlx"])
def test_shipped_scripts_say_what_they_need_and_pass_the_check(name, tmp_path, capsys):
    comment = leading_comment(SCRIPTS / name)
    assert re.search(r"\bneeds?\b", comment, re.I), comment
    assert "lazyrig run-mlx" in comment
    if name != "clean_and_decimate.mlx":
        assert "plugin" in comment and "load_filter_script" in comment
    paths = write_sample(tmp_path / "s", pose="A")
    assert main(["run-mlx", "--check", str(SCRIPTS / name), str(paths["mesh"]), "--motion", str(paths["motion"])]) == 0
    plan = capsys.readouterr().out
    assert plan.startswith("stock:")


def test_stock_script_with_its_comment_loads_in_plain_pymeshlab(tmp_path):
    import pymeshlab

    paths = write_sample(tmp_path / "s", pose="A")
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(paths["mesh"]))
    ms.load_filter_script(str(SCRIPTS / "clean_and_decimate.mlx"))
    ms.apply_filter_script()
    assert 0 < ms.current_mesh().face_number() <= 50000


def test_run_mlx_quiet_prints_only_the_files_written(tmp_path, capsys, private_cache):
    paths = write_sample(tmp_path / "s", pose="A")
    script = str(SCRIPTS / "inspect_candidates.mlx")
    assert main(["run-mlx", script, str(paths["mesh"]), "-o", str(tmp_path / "loud")]) == 0
    loud = capsys.readouterr()
    assert main(["run-mlx", "--quiet", script, str(paths["mesh"]), "-o", str(tmp_path / "quiet")]) == 0
    quiet = capsys.readouterr()
    lines = quiet.out.splitlines()
    assert lines and all(line.startswith("wrote ") for line in lines), quiet.out
    assert not quiet.err.strip()
    assert len(loud.out.splitlines()) > len(lines)
    assert sorted(p.name for p in (tmp_path / "quiet").iterdir()) == sorted(p.name for p in (tmp_path / "loud").iterdir())


PLUGIN = Path(os.environ.get("LAZYRIG_PLUGIN_SO", REPO / "plugin" / "build" / "pymeshlab" / "libfilter_lmsa.so"))


@pytest.mark.skipif(not PLUGIN.exists(), reason=f"{PLUGIN} not built: run plugin/build.sh")
def test_lmsa_script_loads_in_pymeshlab_once_the_plugin_is_loaded(tmp_path):
    """The README's pymeshlab way: load the plugin, then load_filter_script (own process: the
    plugin is process-wide)."""
    paths = write_sample(tmp_path / "s", pose="A")
    code = textwrap.dedent(f"""
        import pymeshlab
        pymeshlab.load_plugin({str(PLUGIN)!r})
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh({str(paths["mesh"])!r})
        ms.load_filter_script({str(SCRIPTS / "inspect_candidates.mlx")!r})
        ms.apply_filter_script()
        print("@@LAYERS", ms.mesh_number())
    """)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    layers = int(next(ln for ln in run.stdout.splitlines() if ln.startswith("@@LAYERS")).split()[1])
    assert layers >= 3  # the mesh, the candidates and the candidate skeleton


def test_a_command_parsed_alone_reads_and_helps_as_with_every_command(capsys):
    """`lazyrig rig ...` builds only the rig command's parser (ALONE): it is the one the full
    parser has from that module, and its help and its errors read the same."""
    import importlib

    from lazyrig.cli import main as cli_main

    full = subcommands(build_parser())
    for name, module in cli_main.ALONE.items():
        alone = subcommands(build_parser((module,)))
        assert set(alone) == {name} and name in full
        importlib.import_module(module)  # the module exists and registers that command
        for argv in ([name, "--help"], [name], [name, "x.obj", "w.bvh", "--no-such-option"]):
            texts = []
            for parser in (build_parser(), build_parser((module,))):
                with pytest.raises(SystemExit):
                    parser.parse_args(argv)
                texts.append(capsys.readouterr())
            assert texts[0] == texts[1], argv
