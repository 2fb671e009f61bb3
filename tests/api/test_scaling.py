"""The scaling study's derived figures: slopes, crossover, its JSON read back, and the
table in docs/firmware.md as the report derives it from the measured study kept beside
it (the study itself takes most of an hour: `spikekal bench scaling`)."""
import json
import math

import pytest

from spikekal.api.bench import StepCost
from spikekal.api.scaling import Accuracy, Scaling, ScalingPoint, SpikeKalPoint
from spikekal.commands.bench import scaling_report
from tests.support.paths import DOCS

MEASURED = DOCS / "figures" / "chain-scaling.json"


def _cost(cycles: float) -> StepCost:
    return StepCost(cycles, cycles / 2, cycles * 1.5, 10.0, cycles / 2)


def _study(kf_power: float, ours_power: float, sizes=(2, 4, 8, 16)) -> Scaling:
    """KF cycles 10 n^kf_power, Spike-Kal's 40 n^ours_power (both gates alike)."""
    accuracy = Accuracy(1.0, 1.0, 1.0)
    points = []
    for n in sizes:
        ours = SpikeKalPoint(n, _cost(40 * n ** ours_power), 4.0 * n, 0.5, accuracy)
        points.append(ScalingPoint(n, 2, _cost(10 * n ** kf_power), 2.0 * n ** 3, 1.0,
                                   accuracy, {"seen": ours, "all": ours}))
    return Scaling(points, 3, 100, 32)


def test_the_slopes_are_the_exponents_of_power_laws():
    slopes = _study(3, 1).slopes()
    assert slopes["KF cycles"] == pytest.approx(3)
    assert slopes["KF MACs"] == pytest.approx(3)
    assert slopes["Spike-Kal (seen) cycles"] == pytest.approx(1)
    assert slopes["Spike-Kal (all) MACs"] == pytest.approx(1)
    assert slopes["Spike-Kal (all) adaptation cycles"] == pytest.approx(1)


def test_the_slopes_leave_out_the_single_observation_size():
    """n = 2 (one mass, one observation) is off the fit: a point there moves nothing."""
    study = _study(3, 1)
    study.points[0].kf = _cost(1e6)
    assert study.slopes()["KF cycles"] == pytest.approx(3)
    assert math.isnan(_study(3, 1, sizes=(2, 4)).slopes()["KF cycles"])


def test_the_crossover_is_where_spikekal_stays_below():
    # 40 n < 10 n^3 from n = 4 on (40 * 2 = 80 against 80 at n = 2: not below)
    assert _study(3, 1).crossover("seen") == 4
    assert _study(1, 1).crossover("seen") is None          # always 4x the KF
    study = _study(3, 1)
    study.points[-1].spikekal["all"] = SpikeKalPoint(16, _cost(1e9), 1.0, 0.0,
                                                     Accuracy(1.0, 1.0, 1.0))
    assert study.crossover("all") is None                  # above again at the largest
    assert study.crossover("seen") == 4


def test_the_json_reads_back_as_the_same_study():
    study = _study(3, 1)
    data = json.loads(json.dumps(study.to_json()))
    again = Scaling.from_json(data)
    assert again == study
    assert scaling_report(again) == scaling_report(study)


def test_the_documented_scaling_table_is_the_measured_studys_report():
    data = json.loads(MEASURED.read_text())
    study = Scaling.from_json(data)
    assert data["slopes"] == pytest.approx(study.slopes())
    assert data["crossover"] == {gate: study.crossover(gate) for gate in study.gates}
    text = (DOCS / "firmware.md").read_text()
    begin = "<!-- BEGIN GENERATED: chain-scaling -->\n```\n"
    start = text.index(begin) + len(begin)
    documented = text[start:text.index("```\n<!-- END GENERATED: chain-scaling -->")]
    assert documented == scaling_report(study) + "\n", \
        "docs/firmware.md: paste the table `spikekal bench scaling` printed for " \
        "docs/figures/chain-scaling.json"
