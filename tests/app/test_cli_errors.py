"""Bad scenario files and bad command lines: a typed error naming the cause, one line, its code.

Each scenario-file case runs both ways: `load_scenario` (the error's type, field and message)
and `clikqp run` in process (one line `clikqp: error: <the same message>`, the error's code).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

from clikqp.app.plots import slug, unique_slugs
from clikqp.app.scenario import MAX_FILE_BYTES, MAX_NESTING, load_scenario
from clikqp.errors import (
    ModelInputError,
    OutputError,
    ScenarioError,
    SolverNotAvailableError,
    UsageError,
)
from tests.app.cli_helpers import (
    BASE,
    ROOT,
    edited,
    error_line,
    method,
    run_main,
    with_methods,
    write,
)

BIG = "1" + "0" * 400  # an integer no float can hold (10^400)


@dataclass(frozen=True)
class BadText:
    """A scenario file broken one way; the ScenarioError field and a part of its message."""

    label: str
    content: Callable[[], str | bytes]
    field: str
    message: str


def _nested_q(levels: int) -> str:
    return edited("q = [180, -90, -90]", "q = " + "[" * levels + "1" + "]" * levels)


BAD_TEXTS = [
    BadText("a Latin-1 byte in a comment",
            lambda: BASE.encode().replace(b"# Case study A", b"# Caf\xe9 study A"),
            "(file)", "not UTF-8 text: byte 0xe9 at line 1, offset 5"),
    BadText("a UTF-16 file", lambda: BASE.encode("utf-16"), "(file)",
            "not UTF-8 text: byte 0xff at line 1, offset 0"),
    BadText("a lone continuation byte in the name on line 3",
            lambda: BASE.encode().replace(b'name = "paper_planar3"', b'name = "\x80"'),
            "(file)", "not UTF-8 text: byte 0x80 at line 3"),
    BadText("a file larger than 1 MiB", lambda: BASE + "#" * MAX_FILE_BYTES, "(file)",
            f"larger than {MAX_FILE_BYTES} bytes"),
    BadText("a NUL byte", lambda: BASE.replace("[robot]", "[robot]\x00"), "(syntax)",
            "not valid TOML"),
    BadText("the empty file", lambda: "", "robot", "missing; expected a table"),
    BadText("arrays nested 3000 deep", lambda: "x = " + "[" * 3000 + "]" * 3000 + "\n" + BASE,
            "(syntax)", f"nested too deeply to read; at most {MAX_NESTING} levels"),
    BadText("inline tables nested 3000 deep",
            lambda: "x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n" + BASE,
            "(syntax)", "nested too deeply to read"),
    # start (1), q (2), then one level per bracket: the number inside 9 brackets is level 11.
    BadText("start.q nested 9 lists deep", lambda: _nested_q(9), "start.q" + "[0]" * 9,
            f"nested 11 levels deep; at most {MAX_NESTING} expected"),
    BadText("start.q nested 8 lists deep (deep enough to read, not a list of numbers)",
            lambda: _nested_q(8), "start.q", "expected a list of numbers"),
    BadText("dotted keys 11 tables deep", lambda: "a.b.c.d.e.f.g.h.i.j.k = 1\n" + BASE,
            "a.b.c.d.e.f.g.h.i.j.k", "nested 11 levels deep"),
    BadText("a 401-digit integer dt", lambda: edited("dt = 0.001", f"dt = {BIG}"),
            "simulation.dt", "integer too large for a float: expected a magnitude of at most "
            "1.798e+308 (got an integer of about 401 digits)"),
    BadText("a 5001-digit integer dt", lambda: edited("dt = 0.001", "dt = 1" + "0" * 5000),
            "(syntax)", "a number cannot be read (Exceeds the limit (4300 digits) for integer "
            "string conversion); expected a magnitude of at most 1.798e+308"),
    BadText("a negative 401-digit link length",
            lambda: edited("[0.5, 0.4, 0.3]", f"[0.5, -{BIG}, 0.3]"),
            "robot.link_lengths[1]", "an integer of about 401 digits"),
    BadText("a 401-digit start angle", lambda: edited("q = [180,", f"q = [{BIG},"),
            "start.q[0]", "integer too large for a float"),
    BadText("a 401-digit harmonic", lambda: edited("cos = [[-0.2,", f"cos = [[{BIG},"),
            "trajectory.cos[0][0]", "integer too large for a float"),
    BadText("2^1024, the first integer beyond a float, as a posture gain",
            lambda: edited("k0 = 250.0", f"k0 = 250.0\nposture_gain = {2**1024}"),
            "defaults.posture_gain", "integer too large for a float"),
    BadText("a 401-digit integer in a method's levels",
            lambda: edited('levels = [["task"], ["objective", "posture"]]', f"levels = [[{BIG}]]"),
            "methods[11].levels[0][0]", "integer too large for a float"),
    BadText("a 401-digit objective order", lambda: edited("order = 2", f"order = {BIG}"),
            "methods[6].order", "integer too large for a float"),
    BadText("a second task's own trajectory with a period shorter than one step",
            lambda: edited("weight = 0.1 ", 'weight = 0.1\n[tasks.trajectory]\ntype = '
                           '"closed_curve"\nperiod = 0.0005\ncenter = [0.0, 0.0, 0.4]\n#',
                           (ROOT / "tasks" / "panda_two_frames.toml").read_text()),
            "tasks[1].trajectory.period", "must be at least one step (dt = 0.001 s)"),
    BadText("a period of 2 s with a subnormal dt (an infinite number of steps)",
            lambda: edited("duration = 0.05", "duration = 5e-324",
                           edited("dt = 0.001", "dt = 5e-324")),
            "trajectory.period", "and a finite number of steps (got 2.0)"),
    BadText("a name with a newline", lambda: edited('"paper_planar3"', '"two\\nlines"'),
            "name", "expected 1 to 200 printable characters on one line"),
    BadText("an empty name", lambda: edited('"paper_planar3"', '""'), "name", "printable"),
    BadText("a name of spaces", lambda: edited('"paper_planar3"', '"   "'), "name", "printable"),
    BadText("a name with a bell character", lambda: edited('"paper_planar3"', '"a\\u0007"'),
            "name", "printable"),
    BadText("a name of 201 characters", lambda: edited('"paper_planar3"', '"' + "n" * 201 + '"'),
            "name", "expected 1 to 200"),
    BadText("a method name with a newline", lambda: edited('"free"', '"fr\\nee"'),
            "methods[0].name", "printable characters on one line (got 'fr\\nee')"),
    BadText("an empty method name", lambda: edited('"OM A"', '""'), "methods[1].name",
            "expected 1 to 200 printable"),
    BadText("a method name with a tab", lambda: edited('"OM A"', '"OM\\tA"'),
            "methods[1].name", "printable"),
    BadText("a method name of 201 characters", lambda: edited('"OM A"', '"' + "m" * 201 + '"'),
            "methods[1].name", "expected 1 to 200"),
    BadText("a date for dt", lambda: edited("dt = 0.001", "dt = 1979-05-27"), "simulation.dt",
            "expected a number (got datetime.date(1979, 5, 27))"),
]


@pytest.mark.parametrize("case", BAD_TEXTS, ids=[c.label for c in BAD_TEXTS])
def test_a_bad_scenario_file_is_a_scenario_error_naming_the_field_in_one_line(
    case, tmp_path, capsys
):
    path = write(tmp_path, case.content())
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    error = info.value
    assert error.field == case.field
    assert str(error).startswith(f"{path}: field '{case.field}': ")
    assert case.message in str(error)
    out = tmp_path / "out"
    code, stdout, err = run_main(["run", str(path), "--no-plots", "--out", str(out)], capsys)
    assert code == ScenarioError.exit_code == 2
    assert error_line(err) == f"clikqp: error: {error}"
    assert stdout == "" and not out.exists()  # refused before anything ran or was written


def test_a_utf8_file_with_a_byte_order_mark_and_crlf_lines_loads(tmp_path):
    path = write(tmp_path, b"\xef\xbb\xbf" + BASE.replace("\n", "\r\n").encode())
    assert load_scenario(path).name == "paper_planar3"


@pytest.mark.parametrize(
    ("label", "where", "message"),
    [
        ("a folder", lambda tmp: tmp, "cannot be read: Is a directory"),
        ("a missing file", lambda tmp: tmp / "nowhere.toml", "No such file or directory"),
        ("/dev/zero (endless)", lambda tmp: Path("/dev/zero"), f"larger than {MAX_FILE_BYTES}"),
        ("a path under a file", lambda tmp: write(tmp, BASE) / "x.toml", "Not a directory"),
    ],
)
def test_a_scenario_path_that_is_not_a_readable_file_is_named(label, where, message, tmp_path,
                                                              capsys):
    path = where(tmp_path)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == "(file)" and message in str(info.value)
    code, _, err = run_main(["run", str(path), "--no-plots", "--out", str(tmp_path / "o")],
                            capsys)
    assert code == 2 and error_line(err) == f"clikqp: error: {info.value}"


@pytest.mark.parametrize(
    ("name", "folder"),
    [("../../escape", "escape"), ("/etc/cron.d/x", "etc_cron_d_x"), ("..", "scenario"),
     ("a\\\\b/c", "a_b_c"), ("Café: OM A", "caf_om_a")],
)
def test_a_scenario_name_with_path_characters_writes_inside_out(name, folder, tmp_path,
                                                                 monkeypatch, capsys):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    path = write(work, edited('"paper_planar3"', f'"{name}"', with_methods(
        [method("free", "projected_gradient")])))
    code, stdout, err = run_main(["run", str(path), "--no-plots"], capsys)
    assert code == 0, err
    assert [p.name for p in (work / "out").iterdir()] == [folder]
    assert (work / "out" / folder / "metrics.json").is_file()
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file()) == [
        "metrics.json", "scenario.toml"]
    assert stdout.startswith(f"{name.replace(chr(92) * 2, chr(92))}: ")


# ----------------------------------------------------------------------------------------------
# --out: created and checked writable before any run
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("label", "out", "message"),
    [
        ("an existing file", lambda tmp: write(tmp, "x", "file"), "exists and is not a folder"),
        ("a folder under a file", lambda tmp: write(tmp, "x", "file") / "sub",
         "cannot create the output folder {out}: Not a directory"),
        ("a device (/dev/full)", lambda tmp: Path("/dev/full"), "exists and is not a folder"),
        ("/proc, which takes no new file", lambda tmp: Path("/proc"),
         "output folder /proc is not writable"),
        ("a folder under /proc", lambda tmp: Path("/proc/clikqp-out"),
         "cannot create the output folder /proc/clikqp-out"),
        ("a name too long for the file system", lambda tmp: tmp / ("o" * 300),
         "cannot create the output folder {out}: File name too long"),
    ],
)
def test_an_out_folder_that_cannot_be_written_is_refused_before_any_run(
    label, out, message, tmp_path, capsys
):
    scenario = write(tmp_path, BASE)
    target = out(tmp_path)
    code, stdout, err = run_main(["run", str(scenario), "--no-plots", "--out", str(target)],
                                 capsys)
    assert code == OutputError.exit_code == 10
    assert message.format(out=target) in error_line(err)
    assert stdout == ""  # no method ran


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder anyway")
def test_a_read_only_out_folder_is_refused(tmp_path, capsys):
    scenario, out = write(tmp_path, BASE), tmp_path / "ro"
    out.mkdir(mode=0o500)
    code, _, err = run_main(["run", str(scenario), "--no-plots", "--out", str(out)], capsys)
    assert code == 10 and "is not writable: Permission denied" in error_line(err)


def test_a_results_file_that_is_a_folder_stops_the_command_before_any_run(tmp_path, capsys):
    scenario, out = write(tmp_path, BASE), tmp_path / "out"
    (out / "metrics.json").mkdir(parents=True)
    code, stdout, err = run_main(["run", str(scenario), "--no-plots", "--out", str(out)], capsys)
    assert code == 10
    assert f"cannot write {out / 'metrics.json'}: Is a directory" in error_line(err)
    assert stdout == ""
    assert [p.name for p in out.iterdir()] == ["metrics.json"]  # no temporary file left


# ----------------------------------------------------------------------------------------------
# The command line itself
# ----------------------------------------------------------------------------------------------


def test_an_unknown_run_method_names_the_known_ones_and_overwrites_nothing(tmp_path, capsys):
    scenario, out = write(tmp_path, BASE), tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("previous\n")
    code, stdout, err = run_main(
        ["run", str(scenario), "--out", str(out), "--methods", "OM A", "nope", "zz"], capsys)
    line = error_line(err)
    assert code == UsageError.exit_code == 2
    assert "--methods: unknown method(s) ['nope', 'zz']" in line
    assert "'free', 'OM A', 'OM B p=2'" in line and str(scenario) in line
    assert (out / "metrics.json").read_text() == "previous\n" and stdout == ""


def test_an_unknown_bench_method_overwrites_no_results_and_exits_non_zero(tmp_path, capsys):
    scenario, out = write(tmp_path, BASE), tmp_path / "bench"
    out.mkdir()
    (out / "results.json").write_text("[1]\n")
    code, _, err = run_main(["bench", str(scenario), "--quiet", "--no-plots", "--out", str(out),
                             "--methods", "nope"], capsys)
    assert code == 2 and "unknown method(s) ['nope']" in error_line(err)
    assert (out / "results.json").read_text() == "[1]\n"
    assert not (out / "results.csv").exists()


def test_an_unknown_bench_solver_is_refused_before_any_run(tmp_path, capsys):
    scenario, out = write(tmp_path, BASE), tmp_path / "bench"
    code, _, err = run_main(["bench", str(scenario), "--quiet", "--out", str(out),
                             "--solvers", "daqp", "nope"], capsys)
    assert code == SolverNotAvailableError.exit_code == 9
    assert "--solvers: QP solver 'nope' is not available; installed solvers:" in error_line(err)
    assert not out.exists()


def test_two_bench_scenarios_with_one_name_are_refused(tmp_path, capsys):
    first, second = write(tmp_path, BASE, "a.toml"), write(tmp_path, BASE, "b.toml")
    code, _, err = run_main(["bench", str(first), str(second), "--quiet", "--out",
                             str(tmp_path / "o")], capsys)
    line = error_line(err)
    assert code == 2 and f"{first} and {second} have the same scenario name" in line


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "the following arguments are required: command"),
        (["run"], "the following arguments are required: scenario"),
        (["bench"], "the following arguments are required: scenarios"),
        (["run", "x.toml", "--bogus"], "unrecognized arguments: --bogus"),
        (["run", "x.toml", "--format", "gif"], "argument --format: invalid choice: 'gif'"),
        (["fly"], "argument command: invalid choice: 'fly'"),
        (["run", "x.toml", "--methods"], "argument --methods: expected at least one argument"),
    ],
)
def test_a_bad_command_line_is_one_usage_line_with_code_2(argv, message, capsys):
    code, stdout, err = run_main(argv, capsys)
    line = error_line(err)
    assert code == UsageError.exit_code == 2
    assert message in line and line.endswith("--help')")
    assert stdout == ""


def test_a_method_that_cannot_be_built_is_refused_before_the_others_run(tmp_path, capsys):
    text = with_methods([
        method("free", "projected_gradient"),
        method("posture only", "hierarchical_qp", 'levels = [["posture"]]'),
    ])
    scenario, out = write(tmp_path, text), tmp_path / "out"
    assert load_scenario(scenario).methods[1].levels == (("posture",),)  # wrong once built
    code, stdout, err = run_main(["run", str(scenario), "--out", str(out)], capsys)
    line = error_line(err)
    assert code == 2
    assert line.startswith(f"clikqp: error: {scenario}: field 'methods[1]': method "
                           "'posture only' cannot be built with solver 'daqp': ")
    assert "every level is empty" in line
    assert stdout == "" and not out.exists()


def test_figure_names_are_unique_and_safe():
    assert slug("../../x") == "x" and slug("..") == "method" and slug("..", "scenario")
    assert len(slug("a" * 500)) == 80
    names = unique_slugs(["OM A", "om-a", "compared", "OM A 2", "///"], reserved=["compared"])
    assert list(names.values()) == ["om_a", "om_a_2", "compared_2", "om_a_2_2", "method"]


def test_the_error_line_is_the_file_s_scenario_error_even_for_a_json_dump(tmp_path, capsys):
    # A JSON file is not TOML: the message says so and where.
    path = write(tmp_path, json.dumps({"name": "x"}), "x.json")
    code, _, err = run_main(["run", str(path)], capsys)
    assert code == 2 and f"{path}: field '(syntax)': not valid TOML" in error_line(err)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("period = 2.0", "period = 0.0005",
         "the trajectory's period = 0.0005 s is shorter than one step dt = 0.001 s"),
        ("duration = 0.05", "duration = 2e4",
         "about 9.98 GiB (10720000536 bytes), above max_memory_bytes"),
    ],
    ids=["period below dt", "too much memory"],
)
def test_what_simulate_would_refuse_is_refused_before_any_method_runs(old, new, message,
                                                                      tmp_path, capsys):
    scenario, out = write(tmp_path, edited(old, new)), tmp_path / "out"
    code, stdout, err = run_main(["run", str(scenario), "--out", str(out)], capsys)
    assert code == ModelInputError.exit_code == 3
    assert message in error_line(err)
    assert stdout == "" and not out.exists()
