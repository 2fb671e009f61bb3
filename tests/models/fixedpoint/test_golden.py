"""The golden fixed-point Spike-Kal: its arithmetic by hand-worked vectors, its accuracy
against the float model (the second model), its trace layout and its formats.

Default: 2 seeds x 600 steps per scenario. Slow: the issue's target, every reported
state of every scenario within 2 % of the float model's MSE over 10 seeds, and no
saturation anywhere.
"""
import numpy as np
import pytest

from spikekal.models.filters.base import run_filter
from spikekal.models.filters.kalman import make_kf
from spikekal.models.filters.spikekal import make_spikekal
from spikekal.models.config import config_for
from spikekal.models.fixedpoint import ir
from spikekal.models.fixedpoint.executor import Stats, finish, pow2exp, recip
from spikekal.models.fixedpoint.golden import build_program, run_golden
from spikekal.models.scenarios import make
from spikekal.models.snn.pem import pow2_exponent
from tests.support.paths import DOCS

SCENARIOS = ("linear", "lorenz", "uav")
TOLERANCE = 0.02          # the issue: MSE within 2 % of the float model


def mse(x, scenario, steps):
    idx = list(scenario.reported)
    return np.mean((x[:steps, idx] - scenario.truth[:steps, idx]) ** 2, axis=0)


# ---- the arithmetic, by hand ------------------------------------------------------------
def test_finish_rounds_half_up_and_saturates_with_a_count():
    stats = Stats()
    assert finish(5, 1, "gain", stats) == 3            # 2.5 -> 3
    assert finish(-5, 1, "gain", stats) == -2          # -2.5 -> -2 (half up, not away)
    assert finish(7, 2, "gain", stats) == 2            # 1.75 -> 2
    assert finish(3 << 40, 8, "gain", stats) == ir.INT32_MAX
    assert finish(-(3 << 40), 8, "gain", stats) == ir.INT32_MIN
    assert stats.saturations == {"gain": 2}
    assert finish(12, -2, "state", stats) == 48        # a negative shift scales up


def test_pow2exp_is_the_float_models_rounding_to_a_power_of_two():
    # 2^b <= a < 1.5 2^b gives b, 1.5 2^b <= a < 2^(b+1) gives b + 1 (leading one, next bit)
    assert [pow2exp(a) for a in (1, 2, 3, 4, 5, 6, 7, 8, 11, 12)] == [0, 1, 2, 2, 2, 3, 3, 3, 3, 4]
    assert pow2exp(0) == pow2exp(-3) == ir.POW2_NONE
    rng = np.random.default_rng(7)
    for a in rng.integers(1, 2 ** 31 - 1, 2000):
        assert pow2exp(int(a)) == pow2_exponent(float(a)), f"a = {a} (seed 7)"


def test_recip_is_a_normalised_reciprocal():
    stats = Stats()
    for a in (1, 3, 1000, 12345, 2 ** 30 + 5, 2 ** 31 - 1):
        r, e = recip(a, "reciprocal", stats)
        # a ~ m 2^e with m its top 15 bits in [2^14, 2^15): r = floor(2^30 / m) ~ 2^(30+e) / a
        m = a >> e if e >= 0 else a << -e
        assert 1 << 14 <= m < 1 << 15 and r == (1 << 30) // m
        assert abs(r * 2.0 ** -(30 + e) * a - 1) < 2 ** -13, a
    assert recip(0, "reciprocal", stats) == (0, 0) and stats.saturations == {"reciprocal": 1}


# ---- against the float model ------------------------------------------------------------
@pytest.mark.parametrize("name", SCENARIOS)
def test_golden_tracks_the_float_model(name):
    steps, ratios = 600, []
    for seed in (0, 1):
        scenario = make(name, seed)
        golden = run_golden(build_program(scenario, steps=steps))
        assert golden.saturations == {}, f"{name} seed {seed}: {golden.saturations}"
        est = run_filter(make_spikekal(scenario), scenario)[0]
        ratios.append(mse(golden.x, scenario, steps) / mse(est, scenario, steps))
    ratio = np.mean(ratios, axis=0)
    assert np.all(np.abs(ratio - 1) < TOLERANCE), f"{name}: fixed/float MSE {ratio.round(4)}"


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_golden_within_two_percent_of_the_float_model_over_ten_seeds(name):
    fixed, floating = [], []
    for seed in range(10):
        scenario = make(name, seed)
        golden = run_golden(build_program(scenario))
        assert golden.saturations == {}, f"{name} seed {seed}: {golden.saturations}"
        fixed.append(mse(golden.x, scenario, scenario.T))
        est = run_filter(make_spikekal(scenario), scenario)[0]
        floating.append(mse(est, scenario, scenario.T))
    ratio = np.mean(fixed, axis=0) / np.mean(floating, axis=0)
    assert np.all(np.abs(ratio - 1) < TOLERANCE), f"{name}: fixed/float MSE {ratio.round(4)}"


@pytest.mark.parametrize("name", ("linear", "lorenz"))
def test_the_kf_variant_is_the_teacher_in_fixed_point(name):
    scenario = make(name, 3)
    golden = run_golden(build_program(scenario, steps=600, variant="kf"))
    est = run_filter(make_kf(scenario), scenario)[0]
    ratio = mse(golden.x, scenario, 600) / mse(est, scenario, 600)
    assert np.all(np.abs(ratio - 1) < 0.01), ratio.round(4)


# ---- layout and formats -----------------------------------------------------------------
def test_trace_words_are_x_and_the_gain_elements_per_step_then_the_learnt_state():
    scenario = make("linear", 0)
    cfg = config_for(scenario)
    golden = run_golden(build_program(scenario, steps=120))
    layout = golden.layout
    assert layout.per_step == scenario.n + len(cfg.gain_elements)
    assert len(golden.words) == layout.words == 120 * layout.per_step + len(layout.final)
    assert golden.x.shape == (120, scenario.n) and golden.K.shape == (120, scenario.n, scenario.m)
    # the final block: every weight, then per output its decoder constant and exponent
    assert [k for k in golden.final if k.startswith("c[")] == [f"c[{e}]" for e in cfg.gain_elements]
    # during the teacher phase the gain is the teacher's: K matches the float KF's to 1e-4
    est_K = run_filter(make_spikekal(scenario), scenario)[1][:100]
    assert np.abs(golden.K[:100].reshape(100, -1) - est_K.reshape(100, -1)).max() < 1e-4


def test_formats_are_fields_of_the_network_configuration():
    scenario = make("lorenz", 0)
    cfg = config_for(scenario)
    run = run_golden(build_program(scenario, cfg, steps=2))
    program = run.program
    assert program.quantities["state"] == cfg.q_x and program.quantities["gain"] == cfg.q_k
    assert program.quantities["nfu.v"] == cfg.q_v and program.quantities["psi"] == cfg.q_psi
    other = run_golden(build_program(scenario, config_for(scenario, q_k=22), steps=2))
    assert other.program.quantities["gain"] == 22
    assert other.words != run.words


def test_fitted_formats_hold_the_float_runs_peaks_and_a_given_config_is_kept():
    """``formats.fit`` lowers a format whose word cannot hold the float model's peak on
    the data (with the margin), never raises one; ``build_program`` fits only the
    configuration it makes itself, so a caller's formats are the ones it runs."""
    from spikekal.models.fixedpoint import formats

    scenario, steps = make("uav", 0), 300
    cfg = config_for(scenario)
    assert formats.fit(scenario, cfg, steps) == cfg      # the a-priori formats suffice here
    fine = cfg.with_(q_n=26)                             # 5 integer bits: it saturates
    given = run_golden(build_program(scenario, fine, steps=steps))
    assert given.program.quantities["normaliser"] == 26 and given.saturations.get("normaliser")
    fitted = formats.fit(scenario, fine, steps)
    assert fitted.q_n < 26 and fitted.with_(q_n=cfg.q_n) == cfg    # nothing else moved
    peak = formats.run_peaks(scenario, fine, steps)["normaliser"]
    assert 2.0 ** (31 - fitted.q_n) >= formats.MARGIN * peak
    assert run_golden(build_program(scenario, fitted, steps=steps)).saturations == {}


def test_det_s_at_a_run_time_scale_holds_what_one_format_cannot(tmp_path):
    """A target seen every 1-8 s: det S spans the step after a fix to the step after an
    8 s gap. At the a-priori q_s (0) one format of det S saturates and the golden run
    diverges; held at a run-time scale (``scale_det_s``: det S and P H^T adj S shifted
    alike by a shift from the bit lengths of S's diagonal) the same q_s runs without a
    saturation within 0.5 % of the float filter's MSE, and ``formats.fit`` chooses the
    scale for this track rather than lowering q_s."""
    from spikekal.models.observations import read_track
    from tests.models.tracking.simulate import sparse_track_csv

    scenario = read_track(sparse_track_csv(tmp_path / "sparse.csv", 0)).scenario
    fitted = build_program(scenario).config
    assert fitted.scale_det_s and fitted.q_s == config_for(scenario).q_s == 0
    known = ~np.isnan(scenario.truth[:, 0])

    def mse(x):
        return np.mean((x[known, :2] - scenario.truth[known, :2]) ** 2, axis=0)

    one = run_golden(build_program(scenario, fitted.with_(scale_det_s=False)))
    assert one.saturations.get("inverse", 0) > 100
    scaled = run_golden(build_program(scenario, fitted))
    assert scaled.saturations == {}
    ratio = mse(scaled.x) / mse(run_filter(make_spikekal(scenario), scenario)[0])
    assert np.all(np.abs(ratio - 1) < 0.005), ratio


def test_the_formats_table_in_the_docs_names_every_field_and_quantity():
    from dataclasses import fields

    from spikekal.models.config import NetworkConfig
    from spikekal.models.fixedpoint.kernels import quantities

    text = DOCS.joinpath("fixed-point.md").read_text()
    table = text[text.index("## Formats"):text.index("## Where it rounds")]
    rows = [line.split("|")[1:3] for line in table.splitlines() if line.startswith("| ")]
    documented_fields = {f.strip().strip("`") for f, _ in rows}
    documented_quantities = {q.strip() for _, q in rows}
    q_fields = {f.name for f in fields(NetworkConfig) if f.name.startswith("q_")}
    assert q_fields <= documented_fields, q_fields - documented_fields
    named = set(quantities(config_for(make("linear", 0))))
    assert named <= {q for cell in documented_quantities for q in cell.split(", ")} | {"(NFU)"}


# ---- the NFU's widths ---------------------------------------------------------------------
def _weight_writes(program):
    return [op.rs2 for op in ir.walk(program.init) if isinstance(op, ir.Nfu)
            and op.name == "nfu.set.w"]


@pytest.mark.parametrize("w_bits", (8, 12, 16))
def test_the_program_writes_weights_within_the_weight_width(w_bits):
    from spikekal.nfu.config import NFUConfig

    scenario = make("linear", 0, steps=20)
    cfg = config_for(scenario)
    nfu = NFUConfig(w_bits=w_bits)
    lo, hi = nfu.signed_range(w_bits)
    writes = _weight_writes(build_program(scenario, cfg, nfu=nfu))
    assert writes and all(lo <= w <= hi for w in writes)
    # the bias synapses start at w_bias = 1.0 threshold: 2^q_v, or the width's bound below it
    assert max(writes) == min(hi, round(cfg.w_bias * 2 ** cfg.q_v))


def test_a_register_that_does_not_fit_the_nfus_width_is_refused():
    from spikekal.errors import UserError
    from spikekal.nfu.config import NFUConfig

    scenario = make("linear", 0, steps=20)
    # V_TH = 2^q_v = 2^14 needs a 16-bit signed membrane; 12 bits hold at most 2047
    with pytest.raises(UserError, match=r"register V_TH = 16384 does not fit .*-2048, 2047"):
        build_program(scenario, nfu=NFUConfig(v_bits=12))
