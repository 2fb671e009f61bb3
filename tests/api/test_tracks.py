"""``filter_observations`` on tracks: a planted glitch gated at its time, irregular time
stamps as missed frames, latitude/longitude as metres, the raw measurements' row."""
from __future__ import annotations

import numpy as np

from spikekal.api import filter_observations
from spikekal.api.filtering import MEASUREMENTS
from tests.models.tracking.simulate import track_csv, turning_track


def test_a_planted_glitch_is_gated_at_its_time_and_the_filters_stay_on_track(tmp_path):
    truth, obs = turning_track(300, seed=3)
    t = np.arange(300.0) + 100.0
    obs[150] += [1900.0, -700.0]                   # one fix 2 km off: 2,000 m/s
    result = filter_observations(track_csv(tmp_path / "g.csv", t, obs, truth))
    assert result.track is not None and result.track.outlier_steps == (150,)
    assert np.isnan(result.scenario.obs[150]).all()
    clean = np.arange(300) != 150
    raw = np.mean((obs[clean] - truth[clean]) ** 2, axis=0)
    mse = result.mse()
    assert np.all(mse["KF"] < raw), (mse["KF"], raw, mse[MEASUREMENTS])


def test_irregular_time_stamps_are_grid_steps_with_missed_frames(tmp_path):
    truth, obs = turning_track(400, seed=4)
    keep = np.sort(np.random.default_rng(5).choice(400, 260, replace=False))
    keep[0] = 0
    result = filter_observations(track_csv(tmp_path / "i.csv", keep * 1.0, obs[keep],
                                           truth[keep]))
    track = result.track
    assert track is not None and track.grid.dt == 1.0
    assert result.scenario.T == keep[-1] + 1 and list(track.grid.slots) == list(keep)
    missed = np.isnan(result.scenario.obs).all(axis=1)
    assert missed.sum() == result.scenario.T - len(keep)
    assert result.scenario.times is not None
    assert list(result.scenario.times) == list(np.arange(keep[-1] + 1.0))
    raw = np.mean((obs[keep] - truth[keep]) ** 2, axis=0)
    mse = result.mse()
    assert np.allclose(mse[MEASUREMENTS], raw)
    assert np.all(mse["KF"] < 0.8 * raw)


def test_latitude_and_longitude_columns_are_metres(tmp_path):
    truth, obs = turning_track(120, seed=6)
    lat0, lon0 = 47.0, 8.0
    scale = 180 / np.pi / 6_371_000

    def lat(p):
        return lat0 + p[:, 1] * scale

    def lon(p):
        return lon0 + p[:, 0] * scale / np.cos(np.radians(lat0))

    lines = ["t,lat,lon,true_lat,true_lon"] + [
        f"{k},{a:.9f},{b:.9f},{c:.9f},{d:.9f}" for k, (a, b, c, d) in
        enumerate(zip(lat(obs), lon(obs), lat(truth), lon(truth), strict=True))]
    (tmp_path / "ll.csv").write_text("\n".join(lines) + "\n")
    result = filter_observations(tmp_path / "ll.csv")
    assert result.scenario.state_names[:2] == ("E", "N")
    raw = result.mse()[MEASUREMENTS]
    assert np.allclose(raw, np.mean((obs - truth) ** 2, axis=0), rtol=0.02)
