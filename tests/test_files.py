"""``spikekal.files``: inputs read with errors naming the path, outputs checked before any
work (identity, folder, devices), written whole or not at all."""
import os
import sys

import pytest

from spikekal.errors import UserError
from spikekal.files import Outputs, check_folder, decode_text, read_bytes, read_text, write_file


def test_read_errors_name_the_path(tmp_path):
    with pytest.raises(UserError, match=f"cannot read {tmp_path}/none: no such file"):
        read_bytes(tmp_path / "none")
    with pytest.raises(UserError, match=f"cannot read {tmp_path}: is a directory, not a file"):
        read_bytes(tmp_path)


def test_read_limit_stops_an_endless_device():
    with pytest.raises(UserError, match="cannot read /dev/zero: larger than 1000 bytes"):
        read_bytes("/dev/zero", limit=1000)


def test_reading_a_small_file_takes_little_memory(tmp_path):
    # found by fuzzing: read(limit + 1) reserved the whole 1 GiB limit for every input
    import tracemalloc

    (tmp_path / "small").write_bytes(bytes(340))
    tracemalloc.start()
    assert read_bytes(tmp_path / "small") == bytes(340)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 4 << 20


def test_text_is_utf8_with_a_bom_dropped_and_bad_bytes_at_line_and_column(tmp_path):
    assert decode_text("f", "\ufeffa,b\n".encode()) == "a,b\n"
    with pytest.raises(UserError, match=r"^f:3:4: byte 0xe9 is not UTF-8 text"):
        decode_text("f", b"a\nb\ncaf\xe9\n")
    assert decode_text("f", b"#caf\xe9", errors="surrogateescape") == "#caf\udce9"
    path = tmp_path / "t.txt"
    path.write_bytes(b"x\n\xff")
    with pytest.raises(UserError, match=f"^{path}:2:1: byte 0xff"):
        read_text(path)


def test_outputs_appear_on_success_and_existing_ones_survive_a_failure(tmp_path):
    keep = tmp_path / "keep.txt"
    keep.write_text("old\n")
    with pytest.raises(RuntimeError):
        with Outputs() as outputs:
            out = outputs.add("-o", keep)
            new = outputs.add("--other", tmp_path / "new.txt")
            out.file.write("half")
            new.file.write("half")
            raise RuntimeError("the command failed")
    assert keep.read_text() == "old\n" and not (tmp_path / "new.txt").exists()
    assert sorted(os.listdir(tmp_path)) == ["keep.txt"]          # no temporary left
    with Outputs() as outputs:
        outputs.add("-o", keep).file.write("new\n")
    assert keep.read_text() == "new\n" and sorted(os.listdir(tmp_path)) == ["keep.txt"]


def test_an_output_keeps_the_mode_of_the_file_it_replaces(tmp_path):
    target = tmp_path / "x.sh"
    target.write_text("old")
    target.chmod(0o750)
    write_file(target, "new")
    assert target.read_text() == "new" and target.stat().st_mode & 0o777 == 0o750
    fresh = tmp_path / "fresh"
    write_file(fresh, b"\x00")
    mask = os.umask(0)
    os.umask(mask)
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~mask


def test_interrupt_keeps_only_the_outputs_that_ask_for_it(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with Outputs() as outputs:
            outputs.add("--trace", tmp_path / "t", keep_on_interrupt=True).file.write("rows")
            outputs.add("--host-trace", tmp_path / "h").file.write("words")
            raise KeyboardInterrupt
    assert sorted(os.listdir(tmp_path)) == ["t"] and (tmp_path / "t").read_text() == "rows"


@pytest.mark.parametrize("link", ["hard", "symbolic", "path"])
def test_an_output_that_is_an_input_is_refused_by_identity(tmp_path, link):
    source = tmp_path / "src.s"
    source.write_text("nop\n")
    alias = {"hard": tmp_path / "hard.s", "symbolic": tmp_path / "sym.s",
             "path": f"{tmp_path}/./src.s"}[link]
    if link == "hard":
        os.link(source, alias)
    elif link == "symbolic":
        alias.symlink_to(source)
    with pytest.raises(UserError, match=f"-o {alias}: is the same file as the input {source}; "
                                        "refusing to overwrite it"):
        Outputs(inputs=[source]).add("-o", alias)
    assert source.read_text() == "nop\n"


def test_two_outputs_to_one_file_are_refused(tmp_path):
    outputs = Outputs()
    outputs.add("-o", tmp_path / "a")
    with pytest.raises(UserError, match=f"--bin {tmp_path}/./a: same file as -o {tmp_path}/a"):
        outputs.add("--bin", f"{tmp_path}/./a")
    outputs.discard()
    assert os.listdir(tmp_path) == []


def test_missing_or_unwritable_directory_and_a_directory_as_output(tmp_path):
    with pytest.raises(UserError, match=f"--out {tmp_path}/no/x: directory {tmp_path}/no does "
                                        "not exist"):
        Outputs().add("--out", tmp_path / "no" / "x")
    with pytest.raises(UserError, match=f"--out {tmp_path}: is a directory, not a file"):
        Outputs().add("--out", tmp_path)
    with pytest.raises(UserError, match="--out /proc/x: cannot write in directory /proc"):
        Outputs().add("--out", "/proc/x")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write any file")
def test_a_read_only_file_is_not_replaced(tmp_path):
    target = tmp_path / "ro"
    target.write_text("keep")
    target.chmod(0o444)
    with pytest.raises(UserError, match="read-only"):
        Outputs().add("-o", target)


def test_a_device_is_written_directly_and_a_full_one_is_an_error_naming_it():
    with Outputs() as outputs:
        outputs.add("-o", "/dev/null", "wb").file.write(b"x" * 100)
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")
    with pytest.raises(UserError, match=r"^-o /dev/full: cannot write: No space left on device"):
        with Outputs() as outputs:
            outputs.add("-o", "/dev/full", "wb").file.write(b"x" * 100)


def test_dash_is_standard_output_for_one_output_only(capfd):
    with Outputs() as outputs:
        outputs.add("--listing", "-").file.write("to stdout\n")
        with pytest.raises(UserError, match="--hex -: only one output can go to standard output"):
            outputs.add("--hex", "-")
    assert capfd.readouterr().out == "to stdout\n"
    assert sys.stdout.closed is False


def test_check_folder_creates_it_and_refuses_a_file(tmp_path):
    check_folder("--out", tmp_path / "a" / "b")
    assert (tmp_path / "a" / "b").is_dir() and os.listdir(tmp_path / "a" / "b") == []
    (tmp_path / "f").write_text("keep")
    with pytest.raises(UserError, match="exists and is not a directory"):
        check_folder("--out", tmp_path / "f")
    with pytest.raises(UserError, match="cannot write in this directory"):
        check_folder("--out", "/proc/self")


def test_a_large_regular_file_is_refused_without_reading_it(tmp_path):
    big = tmp_path / "big"
    with big.open("wb") as f:
        f.truncate(2000)                  # sparse: its size, not its bytes, is the test
    with pytest.raises(UserError, match=f"cannot read {big}: larger than 1000 bytes"):
        read_bytes(big, limit=1000)


def test_an_endless_device_is_refused_after_the_default_limit():
    import resource

    from spikekal.files import DEFAULT_READ_LIMIT

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss << 10
    with pytest.raises(UserError, match=f"/dev/zero: larger than {DEFAULT_READ_LIMIT} bytes"):
        read_bytes("/dev/zero", 16 << 30)            # a trace's limit: not read to the end
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss << 10
    assert peak - before < 4 * DEFAULT_READ_LIMIT
