"""The spikekal command: every subcommand is listed and documented; usage errors are one line."""
import subprocess
import sys

import pytest

from spikekal.commands.cli import COMMANDS, main


def spikekal(*args):
    return subprocess.run([sys.executable, "-m", "spikekal", *args], capture_output=True, text=True)


def test_help_lists_every_subcommand():
    result = spikekal("--help")
    assert result.returncode == 0
    for name in COMMANDS:
        assert f"    {name} " in result.stdout


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_each_subcommand_has_help(name, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([name, "--help"])
    assert exit_info.value.code == 0
    assert "usage: spikekal " + name in capsys.readouterr().out


def test_unknown_command_is_one_line_with_status_2():
    result = spikekal("bogus")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "invalid choice: 'bogus'" in result.stderr
    assert "Traceback" not in result.stderr


def test_a_bug_is_one_line_with_its_place_and_status_70(monkeypatch, capsys):
    import spikekal.commands.compare

    def broken(args):
        raise ValueError("negative count")
    monkeypatch.setattr(spikekal.commands.compare, "run_command", broken)
    assert main(["compare", "a", "b"]) == 70
    assert capsys.readouterr().err == (
        "spikekal compare: internal error: ValueError: negative count "
        f"({__file__}:{broken.__code__.co_firstlineno + 1}); please report it "
        "(SPIKEKAL_TRACEBACK=1 shows the traceback)\n")
    monkeypatch.setenv("SPIKEKAL_TRACEBACK", "1")
    with pytest.raises(ValueError):
        main(["compare", "a", "b"])


def test_ctrl_c_while_the_commands_are_imported_is_status_130():
    # a real SIGINT, delivered while the dispatcher imports and builds the parser (Python's
    # handler is set first: a child of a background job starts with SIGINT ignored)
    code = ("import os, signal, sys\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
            "import spikekal.commands.cli as cli\nbuild = cli.build_parser\n"
            "def interrupted():\n    os.kill(os.getpid(), signal.SIGINT)\n    return build()\n"
            "cli.build_parser = interrupted\nsys.exit(cli.main(['sim', 'x.elf']))\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60)
    assert (result.returncode, result.stdout, result.stderr) == (130, "", "spikekal: interrupted\n")


def test_ctrl_c_during_a_run_is_status_130(monkeypatch, capsys):
    import spikekal.commands.disasm

    def interrupted(args):
        raise KeyboardInterrupt
    monkeypatch.setattr(spikekal.commands.disasm, "run_command", interrupted)
    assert main(["disasm", "x"]) == 130
    assert capsys.readouterr().err == "spikekal disasm: interrupted\n"


@pytest.fixture
def listing_source(tmp_path):
    src = tmp_path / "many.s"
    src.write_text(".rept 20000\nnop\n.endr\n")
    return src


def test_a_full_standard_output_is_an_error_naming_it(listing_source):
    with open("/dev/full", "w") as full:
        result = subprocess.run([sys.executable, "-m", "spikekal", "asm", str(listing_source),
                                 "--listing", "-"], stdout=full, stderr=subprocess.PIPE,
                                text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr == ("spikekal asm: error: standard output: cannot write: No space left "
                             "on device\n")


def test_a_closed_pipe_ends_quietly(listing_source):
    proc = subprocess.Popen([sys.executable, "-m", "spikekal", "asm", str(listing_source),
                             "--listing", "-"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.readline()
    proc.stdout.close()
    assert proc.wait(timeout=60) == 0
    assert proc.stderr.read() == b""


def test_every_argument_of_every_command_has_help():
    import argparse

    from spikekal.commands.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    missing = [f"{name} {action.dest}" for name, parser in sub.choices.items()
               for action in parser._actions if not action.help]
    assert missing == []
