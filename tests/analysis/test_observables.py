"""Analysis reductions against naive loops and analytic cases (SPEC §7)."""
import numpy as np
import pytest
import xarray as xr
import yaml

from segdrop.analysis.observables import droplet_centre, ensemble, reduce, smooth_derivative, table1


def make_trajectory(positions, kind=None, labels=("all",), eps=0.04, t=None, settling=None):
    """A minimal trajectory Dataset: positions (T, N, 3)."""
    n_time, n = positions.shape[:2]
    t = np.arange(n_time) * 0.1 if t is None else t
    kind = np.zeros(n, np.int32) if kind is None else np.asarray(kind, np.int32)
    values = list(range(len(labels))) if labels != ("all",) else [0]
    data = {name: (("time", "particle"), positions[..., k]) for k, name in enumerate("xyz")}
    data["kind"] = ("particle", kind, {"flag_values": np.array(values), "flag_meanings": " ".join(labels)})
    data["settling_speed"] = ("particle", np.ones(n) if settling is None else settling)
    ds = xr.Dataset(data, coords={"time": t})
    ds.attrs["config"] = yaml.safe_dump({"case": {"eps": eps}})
    return ds


def uniform_ball(rng, n, radius=0.5):
    points = rng.normal(size=(n, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    return points * radius * rng.uniform(size=(n, 1)) ** (1 / 3)


def naive_reduce(positions, kind, labels, radius=0.625):
    """Straight loops over frames, groups and particles (independent of the vectorised code)."""
    out = {}
    centre = positions[0].mean(axis=0)
    centres = []
    members_prev = None
    for k in range(positions.shape[0]):
        x = positions[k]
        if members_prev is not None and members_prev:
            shift = np.median([x[i] - positions[k - 1][i] for i in members_prev], axis=0)
            centre = centre + shift
        for _ in range(200):
            members = [i for i in range(len(x)) if np.linalg.norm(x[i] - centre) < radius]
            if not members:
                break
            new = sum(x[i] for i in members) / len(members)
            done = np.linalg.norm(new - centre) < 1e-12
            centre = new
            if done:
                break
        members_prev = [i for i in range(len(x)) if np.linalg.norm(x[i] - centre) < radius]
        centres.append(centre.copy())
        groups = {"all": list(range(len(x)))}
        if len(labels) > 1:
            groups.update({label: [i for i in range(len(x)) if kind[i] == v] for v, label in enumerate(labels)})
        y = x[:, 1]
        y_ref = min(y)
        mean_all = sum(yy - y_ref for yy in y) / len(y)
        for name, idx in groups.items():
            ys = [y[i] for i in idx]
            ave = sum(ys) / len(ys)
            out.setdefault(("P", name), []).append(100 * sum(1 for i in idx if i in members_prev) / len(idx))
            out.setdefault(("y_ave", name), []).append(ave)
            out.setdefault(("y_rms", name), []).append(np.sqrt(sum((v - ave) ** 2 for v in ys) / len(ys)))
            out.setdefault(("y_spread", name), []).append((max(ys) - min(ys)) / 4)
            out.setdefault(("G", name), []).append(sum(v - y_ref for v in ys) / len(ys) / mean_all)
    return out, np.array(centres)


def test_reductions_equal_naive_loops(rng):
    n_time, n = 12, 60
    positions = uniform_ball(rng, n)[None] + np.cumsum(rng.normal(0, 0.05, (n_time, n, 3)), axis=0)
    positions[:, :, 1] -= np.arange(n_time)[:, None] * 0.3
    kind = np.repeat([0, 1], n // 2)
    labels = ("light", "heavy")
    reduced = reduce(make_trajectory(positions, kind, labels))
    expected, centres = naive_reduce(positions, kind, labels)
    np.testing.assert_allclose(reduced["x_c"].values, centres, atol=1e-12)
    for (name, group), values in expected.items():
        np.testing.assert_allclose(reduced[name].sel(group=group).values, values, rtol=1e-12, atol=1e-12,
                                   err_msg=f"{name}/{group}")


def test_uniform_sphere_y_rms():
    rng = np.random.default_rng(3)
    positions = uniform_ball(rng, 20000)[None]
    reduced = reduce(make_trajectory(positions))
    # y_rms of a uniform ball of radius 1/2 is 0.5/sqrt(5); sampling error ~ 0.5/sqrt(5)/sqrt(2 N)
    assert float(reduced["y_rms"].sel(group="all")[0]) == pytest.approx(0.5 / np.sqrt(5), abs=5 * 0.224 / np.sqrt(40000))


def test_rigid_translation_and_particles_moved_away(rng):
    base = uniform_ball(rng, 200)
    t = np.linspace(0, 2, 41)
    speed = 13.7
    positions = base[None] + np.array([0.0, -1.0, 0.0])[None, None] * speed * t[:, None, None]
    reduced = reduce(make_trajectory(positions, t=t))
    assert np.all(reduced["P"].sel(group="all").values == 100.0)
    np.testing.assert_allclose(reduced["U_d"].sel(group="all").values, speed, rtol=1e-9)
    np.testing.assert_allclose(reduced["v_ave"].sel(group="all").values, speed, rtol=1e-9)
    np.testing.assert_allclose(reduced["U_d_ratio"].sel(group="all").values, speed / (1.2 * 200 * 0.04), rtol=1e-9)
    k = 17
    moved = positions.copy()
    moved[-1, :k] += np.array([50.0, 0, 0])
    assert float(reduce(make_trajectory(moved, t=t))["P"].sel(group="all")[-1]) == pytest.approx(100 * (200 - k) / 200, abs=1e-12)


def test_mixing_index_identical_and_lagging_groups(rng):
    n = 4000
    positions = uniform_ball(rng, n)[None]
    kind = rng.permutation(np.repeat([0, 1], n // 2))
    reduced = reduce(make_trajectory(positions, kind, ("light", "heavy")))
    assert float(reduced["G"].sel(group="light")[0]) == pytest.approx(1.0, abs=0.03)
    lagging = positions.copy()
    lagging[0, kind == 0, 1] += 0.3  # light kind sits higher
    reduced = reduce(make_trajectory(lagging, kind, ("light", "heavy")))
    assert float(reduced["G"].sel(group="light")[0]) > 1.2
    assert float(reduced["G"].sel(group="heavy")[0]) < 1.0


def test_mean_shift_stays_with_droplet_leaving_a_tail(rng):
    t = np.linspace(0, 5, 101)
    droplet = uniform_ball(rng, 250)
    tail = rng.uniform(size=(100, 1))
    frames = []
    for time in t:
        body = droplet + np.array([0, -10.0 * time, 0])
        # tail particles stream out of the top of the droplet, spread over up to 20 L above it
        trail = np.column_stack([np.zeros(100), -10.0 * time + 1.0 + tail[:, 0] * 4 * time, np.zeros(100)])
        frames.append(np.vstack([body, trail]))
    positions = np.array(frames)
    centres, inside = droplet_centre(positions)
    np.testing.assert_allclose(centres[:, 1], -10.0 * t + droplet[:, 1].mean(), atol=0.1)
    assert inside[-1, :250].all()


def test_smooth_derivative_is_exact_for_cubics_and_filters_noise(rng):
    t = np.linspace(0, 10, 201)
    y = 2 - 3 * t + 0.4 * t**2 - 0.01 * t**3
    np.testing.assert_allclose(smooth_derivative(t, y), -3 + 0.8 * t - 0.03 * t**2, rtol=1e-9, atol=1e-9)
    noisy = np.sin(t) + rng.normal(0, 1e-3, t.size)
    raw_err = np.abs(np.gradient(noisy, t) - np.cos(t)).max()
    smooth_err = np.abs(smooth_derivative(t, noisy) - np.cos(t))[10:-10].max()
    assert smooth_err < raw_err / 3


def test_ensemble_matches_numpy(rng):
    data = rng.normal(size=(1, 5, 7, 2))
    ds = xr.Dataset({name: (("case", "seed", "time", "group"), data + k) for k, name in enumerate(
        ["P", "y_ave", "v_ave", "v_ave_raw", "U_d", "U_d_raw", "U_d_ratio", "y_rms", "y_spread", "G"])})
    out = ensemble(ds)
    np.testing.assert_allclose(out["P_mean"].values, data.mean(axis=1))
    np.testing.assert_allclose(out["P_sem"].values, data.std(axis=1, ddof=1) / np.sqrt(5))
    assert int(out["n_seeds"].values[0]) == 5


def test_table1_mean_and_sem(rng):
    values = rng.uniform(size=(2, 4, 5))
    ds = xr.Dataset({"mean_settling_speed": (("case", "seed", "group"), values)},
                    coords={"group": [f"bin{b}" for b in range(1, 6)]})
    out = table1(ds)
    np.testing.assert_allclose(out["table1_U"].values, values.mean(axis=1))
    np.testing.assert_allclose(out["table1_U_sem"].values, values.std(axis=1, ddof=1) / 2)


def test_cloud_shape_of_synthetic_ball_disc_ring_and_two_clouds(rng):
    from segdrop.analysis.observables import cloud_shape

    n = 2000
    ball = rng.normal(size=(n, 3))
    ball *= (rng.uniform(size=(n, 1)) ** (1 / 3)) * 0.5 / np.linalg.norm(ball, axis=1, keepdims=True)
    flat = ball * np.array([1.0, 0.5, 1.0])  # squashed vertically by 2: aspect 2
    angle = rng.uniform(0, 2 * np.pi, n)
    ring = np.stack([0.5 * np.cos(angle), 0.02 * rng.normal(size=n), 0.5 * np.sin(angle)], axis=1)
    ring[:, [0, 2]] += 0.02 * rng.normal(size=(n, 2))
    two = np.concatenate([ball[: n // 2], ball[n // 2:] + np.array([3.0, 0.0, 0.0])])
    shape = cloud_shape(np.stack([ball, flat, ring, two]), link=0.2, min_size=200)
    np.testing.assert_allclose(shape["aspect"][:2], [1.0, 2.0], rtol=0.06)
    assert abs(shape["axis_fraction"][0] - 0.146) < 0.025  # uniform ball: 1 - 0.9^1.5
    assert shape["axis_fraction"][2] < 0.01  # ring: the axis is empty
    assert shape["clouds"].tolist() == [1, 1, 1, 2]


def test_fall_events_of_a_rigid_falling_ball_that_then_splits(rng):
    """A ball translating rigidly: no tail, no flattening, no torus; then split in two: break-up at the
    distance fallen when the halves separate (initial radii)."""
    from segdrop.analysis.observables import fall_events, fall_series

    n = 400
    ball = rng.normal(size=(n, 3))
    ball *= (rng.uniform(size=(n, 1)) ** (1 / 3)) * 0.5 / np.linalg.norm(ball, axis=1, keepdims=True)
    t = np.arange(6.0)
    frames = np.repeat(ball[None], len(t), axis=0) - np.array([0.0, 1.0, 0.0]) * t[:, None, None]
    frames[4:, : n // 2, 0] -= 3.0  # from t = 4 the halves lie 3 L apart
    events = fall_events(fall_series(make_trajectory(frames, t=t)))
    assert np.isnan(events["aspect"]) and np.isnan(events["torus"])
    assert events["breakup"] == pytest.approx(8.0)  # fallen 4 L = 8 R0 at t = 4
    assert events["tail"] == pytest.approx(8.0)  # the droplet sphere keeps one half only
    events = fall_events(fall_series(make_trajectory(frames[:4], t=t[:4])))
    assert all(np.isnan(v) for v in events.values())  # rigid ball: nothing happens
