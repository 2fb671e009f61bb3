"""Spike-Kal as firmware on the ISS, checked word for word against the golden model.

Default: 200 steps per scenario (the teacher phase and 100 steps after it), the network
in software, every LANES, a user's CSV with missed frames, the commands' errors.
Slow: every full-length run.
"""
import json

import numpy as np
import pytest

from spikekal.commands.cli import main
from spikekal.api.compile import compile_filter
from spikekal.api.bench import cost_build, step_cost
from spikekal.toolchain.elf import load_image
from spikekal.errors import UserError
from spikekal.models.filters.base import run_filter
from spikekal.models.filters.spikekal import make_spikekal
from spikekal.models.config import config_for
from spikekal.models.fixedpoint import kernels
from spikekal.models.fixedpoint.executor import execute
from spikekal.models.fixedpoint.golden import build_program, run_golden
from spikekal.machine.memory_map import DEFAULT_RAM_SIZE, RAM_BASE
from spikekal.nfu.config import NFUConfig
from spikekal.nfu.semantics import NFUModel
from spikekal.api.machine import (describe_word, first_word_divergence, run_build,
                                  run_on_machine)
from spikekal.models.scenarios import make

SCENARIOS = ("linear", "lorenz", "uav")


def assert_equal(run):
    assert run.equal, f"first divergence: {run.divergence}"
    assert len(run.golden.words) == run.golden.layout.words


@pytest.mark.parametrize("name", SCENARIOS)
def test_firmware_equals_the_golden_model_through_and_after_the_teacher(name):
    run = run_on_machine(make(name, 1), steps=200)
    assert_equal(run)
    assert run.costs.teacher_phase.steps == 100 and run.costs.after_training.steps == 100
    assert 0 < run.costs.nfu_share < 0.2


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_every_full_run_equals_the_golden_model(name):
    scenario = make(name, 0)
    run = run_on_machine(scenario)
    assert_equal(run)
    assert run.golden.layout.steps == scenario.T


def test_the_network_in_software_gives_the_same_words():
    scenario = make("lorenz", 2)
    hardware = run_on_machine(scenario, steps=110)
    software = run_on_machine(scenario, steps=110, no_nfu=True)
    assert_equal(software)
    assert (software.words[:len(software.golden.words)]
            == hardware.words[:len(hardware.golden.words)])
    assert software.costs.nfu_share == 0
    source = software.build.source.splitlines()
    assert "nfu." not in "".join(line.split("#")[0] for line in source
                                 if not line.lstrip().startswith("#"))


def test_lanes_change_the_cycles_by_the_latency_model_alone():
    scenario = make("linear", 4)
    base = None
    for lanes in (1, 2, 4, 8):
        run = run_on_machine(scenario, lanes=lanes, steps=110)
        assert_equal(run)
        latency = sum(lat for _, lat in run.golden.nfu.values())
        fixed = (run.words[:len(run.golden.words)], run.outcome.instret,
                 run.outcome.cycles - latency)
        base = base or fixed
        assert fixed == base, f"LANES {lanes}"


def test_a_narrow_weight_width_is_bit_exact_on_the_iss():
    # 12-bit weights hold at most 2047 = 0.125 threshold at q_v = 14: the bias synapses
    # start at that bound and R-STDP works within it, on the golden model and the machine
    run = run_on_machine(make("linear", 3), steps=120, nfu=NFUConfig(w_bits=12), lanes=2)
    assert_equal(run)
    weights = [v for name, v in run.golden.final.items() if name.startswith("w[")]
    assert -2048 <= min(weights) and max(weights) <= 2047
    wide = run_golden(build_program(make("linear", 3), steps=120))
    assert wide.words != run.golden.words                 # the width changes the filter


def test_network_part_is_cheaper_with_the_nfu():
    scenario = make("linear", 0)
    nfu, soft = step_cost(scenario, after=3), step_cost(scenario, no_nfu=True, after=3)
    assert soft.network >= 5 * nfu.network > 0          # the goal: at least 5x
    assert soft.cycles - nfu.cycles == pytest.approx(soft.network - nfu.network, abs=1)
    kf = step_cost(scenario, variant="kf", after=3)
    assert kf.network == kf.adaptation == 0 and kf.cycles > 0


def test_the_cost_of_a_step_is_measured_past_a_teacher_phase_of_observations():
    """With teacher_phase "observations" and missed frames among the first steps, the
    firmware step_cost runs has the teacher phase's steps (to the 100th observed one)
    and ``after + 1`` more, and the steps it measures are all trained ones."""
    from dataclasses import replace

    scenario = make("linear", 0, steps=160)
    obs = scenario.obs.copy()
    obs[[3, 4, 50, 98]] = np.nan                          # the 100th observation: step 103
    scenario = replace(scenario, obs=obs)
    config = config_for(scenario, teacher_phase="observations")
    build = cost_build(scenario, after=3, config=config)
    assert build.program.steps == 104 + 3 + 1
    cost = step_cost(scenario, after=3, config=config, build=build)
    trained = run_build(scenario, build).costs.phases["after training"]
    assert trained.steps == 4 and cost.cycles > 0


def test_the_marks_alone_give_the_whole_traces_figures():
    # step_cost keeps only the rows at fx_step and the parts' marks; the whole commit
    # trace of the same run gives the same cycles and instructions per step
    scenario = make("linear", 3)
    build = cost_build(scenario, after=4)
    cost = step_cost(scenario, after=4, build=build)
    run = run_build(scenario, build, trace=True)
    at = {s.name: s.value for s in build.linked.symbols if s.name == "fx_step"}
    starts = [i for i, row in enumerate(run.rows) if row[0] == at["fx_step"]]
    a, b = starts[-5], starts[-1]
    assert cost.cycles == (run.rows[b][-1] - run.rows[a][-1]) / 4
    assert cost.instructions == (b - a) / 4
    each = [run.rows[j][-1] - run.rows[i][-1] for i, j in zip(starts[-5:-1], starts[-4:],
                                                               strict=True)]
    assert cost.worst == max(each)


def test_a_users_csv_with_missed_frames(tmp_path, capsys):
    scenario = make("linear", 5, steps=160)
    obs = scenario.obs.copy()
    obs[[20, 21, 120, 150]] = np.nan
    lines = ["t,x,y"] + [f"{t * scenario.dt:.4f},"
                         + ",".join("" if np.isnan(v) else f"{v:.6f}" for v in row)
                         for t, row in enumerate(obs)]
    path = tmp_path / "track.csv"
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert main(["run", "linear", "--obs", str(path), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "bit for bit" in text
    summary = json.loads((out / "run.json").read_text())
    assert summary["equal"] is True and summary["steps"] == 160
    steps = np.load(out / "steps.npz")
    x, dt = steps["x"], scenario.dt
    # a missed frame: the posterior is the prior, x_t = F x_{t-1} (constant velocity)
    for t in (20, 21, 120, 150):
        assert np.array_equal(x[t, 2:], x[t - 1, 2:]), t
        assert np.allclose(x[t, :2], x[t - 1, :2] + dt * x[t - 1, 2:], atol=1e-4), t
    assert not np.allclose(x[19, 2:], x[18, 2:])        # an observed step moves the velocity


def test_a_missed_frame_at_the_settling_step_still_sets_the_read_out_slopes():
    """The slopes are set at the first observed step from n_settle on: a missed frame
    exactly at n_settle once left the network's part at zero for the whole run."""
    scenario = make("linear", 2, steps=130)
    cfg = config_for(scenario)
    scenario.obs[cfg.n_settle] = np.nan
    spikekal = make_spikekal(scenario)
    run_filter(spikekal, scenario)
    assert np.all(spikekal.net.decoder.a > 0)                      # the float model
    program = kernels.build(scenario, cfg, NFUConfig())
    words, _ = execute(program, NFUModel(NFUConfig()))
    a_on = next(v for v in program.variables if v.name == "a_on")
    assert words[a_on.index] == 1                                   # the golden model
    assert run_on_machine(scenario).equal                           # and the machine


def test_run_writes_its_results_and_prints_both_tables(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "uav", "--steps", "120", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    for row in ("Spike-Kal (fixed point, machine)", "Spike-Kal (float)", "KF", "Oracle KF",
                "teacher phase", "after training", "CPI"):
        assert row in text
    header = (out / "steps.csv").read_text().splitlines()[0]
    assert header.startswith("step,x_Horizontal,") and header.endswith(",K_3_1")
    assert (out / "steps.npz").exists()


def test_a_divergence_names_step_quantity_index_and_both_values(monkeypatch, capsys):
    import spikekal.models.fixedpoint.golden as golden

    real = golden.run_golden

    def wrong(*args, **kwargs):
        run = real(*args, **kwargs)
        run.words[3 * run.layout.per_step + 1] += 1          # step 3, x[1]
        return run

    monkeypatch.setattr(golden, "run_golden", wrong)
    assert main(["run", "linear", "--steps", "5", "--trace"]) == 1
    text = capsys.readouterr().out
    assert "MISMATCH" in text and "step 3, x[1]" in text
    assert text.count("core   0: 3 0x") >= 10                # the instructions before it


def test_describe_word_walks_the_layout():
    scenario = make("lorenz", 0)
    golden = run_golden(build_program(scenario, steps=3))
    layout, cfg = golden.layout, config_for(scenario)
    assert describe_word(0, layout, cfg)[1] == "x"
    step, quantity, _, _ = describe_word(layout.n, layout, cfg)
    assert (step, quantity) == (0, "K")
    assert describe_word(3 * layout.per_step, layout, cfg)[1].startswith("w")
    expected = list(golden.words)
    got = list(expected)
    got[layout.per_step + 2] ^= 1
    assert first_word_divergence(expected, got, layout, cfg, None).step == 1


def test_compile_writes_an_elf_and_readable_assembly(tmp_path, capsys):
    elf, asm = tmp_path / "fw.elf", tmp_path / "fw.s"
    assert main(["compile", "lorenz", "--steps", "50", "-o", str(elf), "-S", str(asm)]) == 0
    entry, segments = load_image(elf, RAM_BASE, DEFAULT_RAM_SIZE)
    assert entry == RAM_BASE and segments
    source = asm.read_text()
    for comment in ("# ---- one step", "xh[0]", "nfu.tick", "# ---- final"):
        assert comment in source
    build = compile_filter(make("lorenz", 0), steps=50)
    assert build.source == source


@pytest.mark.parametrize("argv, message", [
    (["compile", "nosuch", "-o", "x.elf"], "invalid choice"),
    (["compile", "linear", "--steps", "0", "-o", "x.elf"], "--steps must be at least 1"),
    (["compile", "linear", "--steps", "5000", "-o", "x.elf"], "has 3000 steps"),
    (["compile", "linear", "--obs", "missing.csv", "-o", "x.elf"], "missing.csv"),
    (["compile", "linear", "--obs", "long.csv", "-o", "x.elf"], "does not fit"),
    (["run", "linear", "--plot"], "--plot needs --out"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    if "long.csv" in argv:      # 22,000 observation rows are 264 KB of table: past the 256 KiB RAM
        (tmp_path / "long.csv").write_text("t,x,y\n" + "".join(f"{t / 100},{t % 7},{t % 5}\n"
                                                               for t in range(22_000)))
    with pytest.raises(SystemExit) as stop:
        status = main(argv)
        raise SystemExit(status)
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1] and "Traceback" not in "".join(err)
    assert not (tmp_path / "x.elf").exists()


def test_compile_filter_refuses_a_program_past_the_ram():
    with pytest.raises(UserError, match="does not fit"):
        compile_filter(make("uav", 0), ram_size=32 * 1024)


def test_a_track_runs_on_the_machine_with_the_noise_filter_estimates(tmp_path):
    """``run --obs`` on a track with gaps in its stamps: the scenario ``spikekal filter``
    makes (the same grid, model and estimated noise), bit for bit on the ISS, the
    machine's accuracy within 2 % of the float Spike-Kal's over the rows with truth."""
    from spikekal.api import choose_scenario, filter_observations, run_on_machine
    from spikekal.api.machine import accuracy_table
    from tests.models.tracking.simulate import track_csv, turning_track

    truth, obs = turning_track(240, seed=2)
    keep = np.sort(np.random.default_rng(3).choice(np.arange(1, 240), 199, replace=False))
    keep = np.concatenate([[0], keep])
    path = track_csv(tmp_path / "track.csv", keep * 1.0, obs[keep], truth[keep])
    scenario = choose_scenario("linear", obs=path)
    track = filter_observations(path).track
    assert track is not None and scenario.T == keep[-1] + 1
    assert np.array_equal(scenario.Q, track.scenario.Q)
    assert np.array_equal(scenario.obs, track.scenario.obs, equal_nan=True)
    run = run_on_machine(scenario)
    assert run.equal
    table = accuracy_table(run)
    assert np.allclose(table["Spike-Kal (fixed point, machine)"], table["Spike-Kal (float)"],
                       rtol=0.02)
    # a track's teacher phase counts observed steps: it ends after the grid step of the
    # 100th row (the first is step 0), for the cycles and the energy alike
    teacher = int(keep[99]) + 1
    assert scenario.network == {"teacher_phase": "observations", "gap_classes": 8}
    assert run.costs.phases["teacher phase"].steps == teacher
    assert run.costs.phases["after training"].steps == scenario.T - teacher
    assert run.costs.energy["teacher phase"].steps == teacher


@pytest.mark.parametrize("seed", [0, 1])
def test_a_sparse_track_runs_on_the_machine_with_its_gap_classes(tmp_path, seed):
    """A target seen every 1-8 s on a 1 s grid: the gain of each gap class (the float
    model's ``test_gap_classes_give_a_sparse_track_the_kfs_accuracy``) and det S at a
    run-time scale on the machine, bit for bit on the ISS, its accuracy within 2 % of the
    float filter's; on seed 1 the position gains reach their box's top of 1
    (``test_a_measured_states_gain_stays_at_most_one``), exactly."""
    from spikekal.api import choose_scenario, run_on_machine
    from spikekal.api.machine import accuracy_table
    from tests.models.tracking.simulate import sparse_track_csv

    path = sparse_track_csv(tmp_path / "sparse.csv", seed)
    run = run_on_machine(choose_scenario("linear", obs=path))
    assert run.equal and run.config.scale_det_s
    assert {"class_c[1][0]", "class_c[7][3]"} <= set(run.golden.final)
    own = run.golden.K[:, [0, 1], [0, 1]]              # the measured elements (0, 3)
    assert own.max() <= 1.0 and (seed != 1 or own.max() == 1.0), seed
    table = accuracy_table(run)
    assert np.allclose(table["Spike-Kal (fixed point, machine)"], table["Spike-Kal (float)"],
                       rtol=0.02), table


def test_the_firmware_runs_alike_on_the_unit_made_for_its_network():
    """A unit with the network's layer descriptors fixed too (``network_nfu`` "network",
    ``spikekal synth --nfu lorenz``) takes the firmware's descriptor writes as the values
    it holds: the golden model's words are those on the unit Spike-Kal runs on, and the
    ISS computes them word for word."""
    from spikekal.engines.simulate import simulate
    from spikekal.models.fixedpoint.kernels.network import network_nfu
    from spikekal.nfu.registers import index_of

    build = compile_filter(make("lorenz", 1), steps=120)
    config = build.program.config
    unit = network_nfu(config, 1, build.program.nfu or NFUConfig(), fixed="network")
    assert unit.fixed_value("L1_POST_COUNT") == 1 and unit.fixed_value("L3_PRE_COUNT") == 0
    golden = run_golden(build.program, nfu=unit)
    assert golden.words == run_golden(build.program).words
    model = NFUModel(unit)
    assert model.state.registers[index_of("L0_POST_COUNT")] == 2    # from reset
    sim = simulate(build.entry, build.segments, nfu=unit, ram_size=build.ram_size)
    assert sim.host_trace[:len(golden.words)] == [w & 0xFFFFFFFF for w in golden.words]
