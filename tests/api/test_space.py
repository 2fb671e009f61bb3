"""The design-space file of ``spikekal explore``: what it accepts, the grid it spans, and
every bad key or value named with what is allowed."""
import pytest

from spikekal.api.space import allowed_knobs, network_config, nfu_config, parse_space, read_space
from spikekal.errors import UserError
from spikekal.models.scenarios import make

FULL = """
scenarios = ["lorenz", "uav"]
seeds = [3, 1]
steps = 400
after = 16
[knobs]
lanes = {start = 1, stop = 8, factor = 2}
n_train = {start = 60, stop = 100, step = 20}
w_bits = [12, 16]
state_inputs = [[], [0]]
pem_stagger = [true, false]
[hardware]
measure = "synth"
target = "xilinx"
timeout = 600
"""


def test_a_space_names_scenarios_seeds_knobs_and_settings():
    space = parse_space(FULL, "full.toml", "full")
    assert space.scenarios == ("lorenz", "uav") and space.seeds == (3, 1)
    assert (space.steps, space.after) == (400, 16)
    assert (space.hardware.measure, space.hardware.target, space.hardware.timeout) == (
        "synth", "xilinx", 600)
    assert space.knobs == {"lanes": (1, 2, 4, 8), "n_train": (60, 80, 100), "w_bits": (12, 16),
                           "state_inputs": ((), (0,)), "pem_stagger": (True, False)}
    assert space.size == 4 * 3 * 2 * 2 * 2 and space.search.method == "grid"
    grid = space.grid()
    assert len(grid) == space.size and len({str(p) for p in grid}) == space.size
    assert grid[:2] == [{"lanes": 1, "n_train": 60, "w_bits": 12, "state_inputs": (),
                         "pem_stagger": True},
                        {"lanes": 1, "n_train": 60, "w_bits": 12, "state_inputs": (),
                         "pem_stagger": False}]       # the last knob varies fastest


def test_the_defaults_are_every_scenario_one_seed_no_knob():
    space = parse_space("")
    assert space.scenarios == ("linear", "lorenz", "uav") and space.seeds == (0,)
    assert space.grid() == [{}] and space.steps is None
    # place and route of the machine on an ECP5-25F, one seed
    assert (space.hardware.measure, space.hardware.device, space.hardware.seeds) == (
        "pnr", "ecp5-25k", 1)


def test_a_point_sets_the_network_and_the_nfu():
    scenario = make("lorenz", 0, steps=50)
    point = {"lanes": 4, "w_bits": 12, "ticks": 16, "state_inputs": (0, 1)}
    cfg = network_config(scenario, point)
    assert cfg.ticks == 16 and cfg.state_inputs == (0, 1) and len(cfg.input_range) == 2
    assert cfg.neurons == 2 + 1 + cfg.n_outputs               # two inputs and the bias
    nfu = nfu_config(point)
    assert (nfu.lanes, nfu.w_bits, nfu.v_bits) == (4, 12, 24)


def test_the_search_table():
    space = parse_space('scenarios = ["linear"]\n[search]\nmethod = "nsga2"\ntrials = 30\n'
                        'population = 6\nseed = 4\n[knobs]\nticks = [4, 8]')
    assert (space.search.method, space.search.trials, space.search.population,
            space.search.seed) == ("nsga2", 30, 6, 4)


@pytest.mark.parametrize("text, words", [
    ("x = [", ["not a TOML file"]),
    ("colour = 1", ["unknown key colour", "allowed: scenarios, seeds"]),
    ('scenarios = ["circle"]', ["scenarios", "linear, lorenz, uav"]),
    ('scenarios = ["uav", "uav"]', ["scenarios", "each once"]),
    ("seeds = 0", ["seeds = 0", "[1, 10000]"]),
    ("seeds = [1, 1]", ["seeds", "distinct"]),
    ("steps = 1", ["steps = 1", "[2, 1000000]"]),
    ("after = 0", ["after = 0", "[1, 10000]"]),
    ("after = 20", ["after = 20", "multiple of every pem_every (8)"]),
    ("[knobs]\npem_every = [16, 64]", ["after = 32", "pem_every (64)"]),
    ("knobs = 3", ["knobs must be a table"]),
    ("[knobs]\nspeed = [1]", ["unknown knob knobs.speed", "allowed: lanes, w_bits"]),
    ("[knobs]\nn_state = [2]", ["unknown knob knobs.n_state"]),
    ("[knobs]\nlanes = [3]", ["knobs.lanes = 3", "must be 1..8, a power of two"]),
    ("[knobs]\nw_bits = [40]", ["knobs.w_bits = 40", "2..32"]),
    ("[knobs]\nticks = [3]", ["knobs.ticks = 3", "power of two in [1, 256]"]),
    ("[knobs]\nticks = 8", ["knobs.ticks = 8", "a list of values or a range"]),
    ("[knobs]\nticks = []", ["knobs.ticks", "empty"]),
    ("[knobs]\nticks = [8, 8]", ["knobs.ticks", "twice"]),
    ("[knobs]\nticks = {start = 4, stop = 16}", ["knobs.ticks", "one of step or factor"]),
    ("[knobs]\nticks = {start = 4, stop = 2, step = 1}", ["knobs.ticks", "below start"]),
    ("[knobs]\nticks = {start = 4, stop = 8, factor = 1}", ["knobs.ticks", "factor >= 2"]),
    ("[knobs]\nticks = {start = 4, stop = 8, by = 1}", ["unknown key knobs.ticks.by"]),
    ("[knobs]\nadapt = [1]", ["knobs.adapt = 1", "true or false"]),
    ("[knobs]\nv_th = [\"big\"]", ["knobs.v_th", "number"]),
    ("[knobs]\nn_settle = [500]", ["knobs.n_settle = 500", "[0, 100]"]),
    ("[knobs]\nstate_inputs = [[5]]", ["knobs.state_inputs = [5]", "[0, 3]"]),
    ('[hardware]\ntarget = "ecp5"', ["hardware.target = 'ecp5'", "ice40, xilinx"]),
    ('[hardware]\nmeasure = "fmax"', ["hardware.measure = 'fmax'", "none, synth, pnr"]),
    ('[hardware]\nmeasure = 3', ["hardware.measure = 3", "none, synth, pnr"]),
    ('[hardware]\ndevice = "ecp5-5k"', ["hardware.device = 'ecp5-5k'", "ecp5-25k", "up5k"]),
    ("[hardware]\nseeds = 0", ["hardware.seeds = 0", "1..20"]),
    ("[hardware]\nseeds = 2.5", ["hardware.seeds = 2.5", "1..20"]),
    ("[hardware]\ntimeout = -1", ["hardware.timeout", "seconds > 0"]),
    ("[hardware]\nclock = 1", ["unknown key hardware.clock",
                                "measure, device, seeds, target, timeout"]),
    ('[search]\nmethod = "annealing"', ["search.method", "grid, nsga2"]),
    ('[search]\nmethod = "nsga2"', ["search.trials is missing"]),
    ("[search]\ntrials = 5", ["search.trials", "nsga2"]),
    ('[search]\nmethod = "nsga2"\ntrials = 0', ["search.trials = 0", "[1, 100000]"]),
])
def test_a_bad_space_names_the_key_and_what_is_allowed(text, words):
    with pytest.raises(UserError) as info:
        parse_space(text, "bad.toml")
    message = str(info.value)
    assert message.startswith("bad.toml: ")
    for word in words:
        assert word in message, message


def test_a_grid_too_large_is_refused_before_any_work():
    text = 'scenarios = ["linear"]\n[knobs]\n' + "\n".join(
        f"{k} = {{start = 0, stop = 9, step = 1}}"
        for k in ("k_trace", "k_elig", "k_dec", "k_lr_w", "k_lr_c", "k_box"))
    with pytest.raises(UserError, match="the grid has 1000000 points; at most 100000"):
        parse_space(text, "big.toml")


def test_a_missing_space_file_is_named(tmp_path):
    with pytest.raises(UserError, match=r"cannot read .*nothing\.toml: no such file"):
        read_space(tmp_path / "nothing.toml")


def test_the_network_knobs_are_the_configurations_free_fields():
    knobs = allowed_knobs()
    assert {"lanes", "w_bits", "state_inputs", "ticks", "pem_every", "n_train", "q_v"} <= set(knobs)
    assert not {"n_state", "gain_elements", "input_range", "v_bits"} & set(knobs)


def test_the_examples_are_valid_spaces():
    from tests.support.paths import ROOT

    # examples/ holds model files too (docs/models.md); these are the space files
    spaces = {name: read_space(ROOT / "examples" / f"{name}.toml")
              for name in ("small", "study", "search", "search-grid")}
    study = spaces["study"]
    # the study the issue asks for: LANES 1-8, three tick counts, two weight widths, all
    # three scenarios
    assert study.knobs["lanes"] == (1, 2, 4, 8) and len(study.knobs["ticks"]) == 3
    assert len(study.knobs["w_bits"]) == 2 and study.scenarios == ("linear", "lorenz", "uav")
    assert study.hardware.label == "pnr ecp5-25k x1"
    assert spaces["small"].hardware.measure == "none"         # under 3 minutes: no tools
    grid, search = spaces["search-grid"], spaces["search"]
    assert grid.knobs == search.knobs and grid.search.method == "grid"
    # the same measurement settings, or the rows could not be compared
    assert (grid.seeds, grid.steps, grid.hardware) == (search.seeds, search.steps, search.hardware)
    assert search.search.trials * 10 >= grid.size > search.search.trials * 9   # a tenth


def test_the_errors_the_docs_quote_are_the_errors_given():
    from tests.support.paths import DOCS

    text = (DOCS / "exploration.md").read_text()
    for content in ("[knobs]\nticks = [3]", "[knobs]\nspeed = [1]", "after = 20"):
        with pytest.raises(UserError) as info:
            parse_space(content, "bad.toml")
        quoted = f"spikekal explore: error: {info.value}"
        if "unknown knob" in quoted:                     # the docs cut the list short
            quoted = quoted[:quoted.index("state_inputs, ") + len("state_inputs, ")]
        assert quoted in text, quoted
