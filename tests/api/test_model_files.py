"""Model files on the machine and on the command line: the shipped nonlinear and coupled
models bit for bit on the ISS (default: a few hundred steps through and after the
teacher phase; slow: whole runs, and on pysim), the commands' --model, a bad file as
one line naming its line and key, exit status 2."""
import json

import pytest

from spikekal.api import load_model, simulate_model
from spikekal.api.machine import run_on_machine
from spikekal.commands.cli import main
from spikekal.models.chain import chain_model
from spikekal.models.config import config_for
from spikekal.models.scenarios.simulation import simulate
from tests.hw.test_spikekal_rtl import on_both
from tests.support.paths import EXAMPLES

SHIPPED = ("pendulum", "chain8", "chain16")


def assert_equal(run):
    assert run.equal, f"first divergence: {run.divergence}"
    assert len(run.golden.words) == run.golden.layout.words


def test_the_pendulum_through_and_after_the_teacher():
    run = run_on_machine(simulate_model(EXAMPLES / "pendulum.toml", 1), steps=180)
    assert_equal(run)
    assert run.costs.teacher_phase.steps == 100 and run.costs.after_training.steps == 80
    assert not run.golden.saturations


def test_a_coupled_chain_with_blocks_of_four():
    # chain4: 8 gains, the adaptation's blocks of 4 by LDL^T; a shorter teacher phase
    # than the model's (n_train 800) reaches the steps after it in a few seconds
    scenario = simulate(chain_model(4), 2, steps=250)
    cfg = config_for(scenario, n_train=100)
    assert len(cfg.adapted_elements) == 8
    run = run_on_machine(scenario, steps=230, config=cfg)
    assert_equal(run)
    assert run.costs.after_training.steps == 130


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_model_whole_run(name):
    model = load_model(EXAMPLES / f"{name}.toml")
    scenario = simulate_model(model, 0)
    run = run_on_machine(scenario)
    assert_equal(run)
    assert run.golden.layout.steps == scenario.T and not run.golden.saturations


@pytest.mark.slow
def test_a_network_of_several_layers_with_the_teacher_of_many_observations():
    # chain8: 16 outputs in two layers; the teacher of chain4 observed at 4 places
    # (every position: S of 4 x 4 by LDL^T)
    scenario = simulate(chain_model(8), 1, steps=250)
    assert_equal(run_on_machine(scenario, steps=230, config=config_for(scenario, n_train=100)))
    text = (EXAMPLES / "chain8.toml").read_text().replace(
        "H = [[1, 0, 0, 0, 0, 0, 0, 0],\n     [0, 0, 0, 1, 0, 0, 0, 0]]",
        "H = [[1, 0, 0, 0, 0, 0, 0, 0],\n     [0, 1, 0, 0, 0, 0, 0, 0],\n"
        "     [0, 0, 1, 0, 0, 0, 0, 0],\n     [0, 0, 0, 1, 0, 0, 0, 0]]").replace(
        'observations = ["y1", "y4"]', 'observations = ["y1", "y2", "y3", "y4"]').replace(
        'R = { diagonal = ["r ** 2", "r ** 2"] }', 'R = { diagonal = ["r ** 2", "r ** 2", '
        '"r ** 2", "r ** 2"] }')
    from spikekal.models.modelfile.reader import parse_model
    wide = simulate(parse_model(text, "chain8-4.toml"), 0, steps=150)
    assert wide.m == 4
    assert_equal(run_on_machine(wide, steps=120, variant="kf"))


@pytest.mark.slow
@pytest.mark.parametrize("name", ("pendulum", "chain4"))
def test_a_model_file_on_pysim_equals_the_iss_row_for_row(name):
    if name == "pendulum":
        on_both(simulate_model(EXAMPLES / "pendulum.toml", 0), "pysim", 110)
    else:
        scenario = simulate(chain_model(4), 0, steps=120)
        on_both(scenario, "pysim", 105, config=config_for(scenario, n_train=100))


# ---- the commands --------------------------------------------------------------------------

def test_run_and_compile_a_model_file(tmp_path, capsys):
    model = str(EXAMPLES / "pendulum.toml")
    assert main(["run", "--model", model, "--steps", "30", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "bit for bit" in out and "pendulum.toml seed 2" in out and "Oracle EKF" in out
    elf = tmp_path / "fw.elf"
    assert main(["compile", "--model", model, "--variant", "kf", "--steps", "20",
                 "-o", str(elf)]) == 0
    assert elf.stat().st_size > 1000 and "for a 256 KiB RAM" in capsys.readouterr().out


def test_reproduce_a_model_file(tmp_path, capsys):
    out = tmp_path / "results"
    assert main(["reproduce", "--model", str(EXAMPLES / "pendulum.toml"), "--seeds", "1",
                 "--steps", "150", "--jobs", "1", "--out", str(out)]) == 0
    table = json.loads((out / "pendulum.json").read_text())
    assert {"EKF", "Oracle EKF", "Spike-Kal", "Spike-Kal (fixed point)"} <= set(table["methods"])
    assert set(table["methods"]["Spike-Kal"]["mse"]) == {"theta", "omega"}


def test_filter_a_csv_with_a_model_file(tmp_path, capsys):
    scenario = simulate_model(EXAMPLES / "pendulum.toml", 4, steps=200)
    csv = tmp_path / "angles.csv"
    csv.write_text("t,angle,true_theta\n" + "".join(
        f"{t * 0.01:.2f},{z:.6f},{x:.6f}\n"
        for t, (z, x) in enumerate(zip(scenario.obs[:, 0], scenario.truth[:, 0], strict=True))))
    assert main(["filter", str(csv), "--model", str(EXAMPLES / "pendulum.toml")]) == 0
    out = capsys.readouterr().out
    assert "model pendulum" in out and "MSE theta" in out and "Spike-Kal" in out
    assert main(["run", "--model", str(EXAMPLES / "pendulum.toml"), "--obs", str(csv),
                 "--steps", "30"]) == 0
    out = capsys.readouterr().out
    assert "bit for bit" in out and "angles.csv" in out
    assert not any(line.startswith("Oracle") for line in out.splitlines())   # no oracle row


@pytest.mark.parametrize("argv, message", [
    (["run", "--model", "bad.toml"], "bad.toml:4: model.F[0][1]: unknown symbol 'tau'"),
    (["compile", "--model", "bad.toml", "-o", "x.elf"],
     "bad.toml:4: model.F[0][1]: unknown symbol 'tau'"),
    (["reproduce", "--model", "bad.toml"], "bad.toml:4: model.F[0][1]: unknown symbol 'tau'"),
    (["filter", "data.csv", "--model", "bad.toml"],
     "bad.toml:4: model.F[0][1]: unknown symbol 'tau'"),
    (["bench", "run", "--model", "bad.toml"], "bad.toml:4: model.F[0][1]: unknown symbol 'tau'"),
    (["run", "linear", "--model", "bad.toml"], "one of them"),
    (["reproduce"], "give a scenario"),
    (["run", "--model", "missing.toml"], "missing.toml"),
])
def test_a_bad_model_file_is_one_line_and_exit_2(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text('[model]\nstates = ["x", "v"]\nobservations = ["y"]\n'
                                       'F = [[1, "tau"], [0, 1]]\ndt = 0.1\n')
    (tmp_path / "data.csv").write_text("t,y\n0,1\n0.1,2\n0.2,3\n")
    with pytest.raises(SystemExit) as stop:
        raise SystemExit(main(argv))
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0], err
    assert not (tmp_path / "x.elf").exists()
