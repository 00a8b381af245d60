"""The traction motor as a map (docs/model.md §8): the record's checks, the map kernels against their NumPy twins,
the d-q motor sampled as a map against the d-q kernels, and map files."""
import dataclasses

import numpy as np
import pytest

from dp_hev import load_parameters
from dp_hev.errors import InputError
from dp_hev.model import powertrain as kern
from dp_hev.model import powertrain_reference as ref
from dp_hev.model.map_tables import write_map_csv
from dp_hev.model.traction_maps import TractionMap, traction_map_from_dq


@pytest.fixture(scope="module")
def paper():
    return load_parameters("series-hev")


@pytest.fixture(scope="module")
def sampled(paper):
    """The paper's d-q motor sampled every 5 rad/s and 4 N m (coarse enough to be quick, fine enough to compare)."""
    return traction_map_from_dq(paper, 5.0, 4.0)


def _with_map(params, tmap):
    return dataclasses.replace(params, motor=dataclasses.replace(params.motor, model="map", map=tmap))


def _small(**change):
    """A 3 x 5 loss map, valid unless ``change`` breaks it."""
    d = dict(speed_rad_per_s=(0.0, 100.0, 200.0), torque_N_m=(-100.0, -50.0, 0.0, 50.0, 100.0),
             torque_max_N_m=(100.0, 80.0, 40.0), torque_min_N_m=(-100.0, -80.0, -60.0),
             loss_W=((50.0, 20.0, 0.0, 20.0, 50.0), (900.0, 400.0, 100.0, 400.0, 900.0),
                     (1900.0, 800.0, 300.0, 800.0, 1900.0)))
    d.update(change)
    return TractionMap(**d)


@pytest.mark.parametrize("change, message", [
    (dict(speed_rad_per_s=(0.0, 200.0, 100.0)), "speed_rad_per_s.*strictly increasing"),
    (dict(torque_N_m=(-100.0, -50.0, 0.0, 50.0, 50.0)), "torque_N_m.*strictly increasing"),
    (dict(loss_W=((np.nan, 20.0, 0.0, 20.0, 50.0),) + ((1.0,) * 5,) * 2), r"loss_W.*nan at index \[0, 0\].*>= 0"),
    (dict(loss_W=((-1.0, 20.0, 0.0, 20.0, 50.0),) + ((1.0,) * 5,) * 2), r"loss_W.*-1 at index \[0, 0\]"),
    (dict(loss_W=((1.0,) * 4,) * 3), r"loss_W.*shape \(speeds, torques\) = \(3, 5\)"),
    (dict(loss_W=None, efficiency=((0.9,) * 5, (0.9,) * 5, (1.2,) * 5)), r"efficiency.*1.2 at index \[2, 0\].*\(0, 1\]"),
    (dict(loss_W=None, efficiency=((0.9,) * 5, (0.0,) * 5, (0.9,) * 5)), r"efficiency.*0 at index \[1, 0\]"),
    (dict(efficiency=((0.9,) * 5,) * 3), "one of loss_W .W. and efficiency"),
    (dict(loss_W=None), "one of loss_W"),
    (dict(torque_max_N_m=(100.0, 120.0, 40.0)), r"torque_max_N_m.*120 N m at index 1.*within the map's torques"),
    (dict(torque_min_N_m=(-100.0, -80.0, -160.0)), r"torque_min_N_m.*-160 N m at index 2.*within the map's torques"),
    (dict(torque_max_N_m=(100.0, 80.0)), "torque_max_N_m.*one value per map speed .3."),
    (dict(torque_min_N_m=(-100.0, 10.0, -60.0)), "torque_min_N_m.*values >= 0"),
])
def test_a_bad_map_is_one_line_naming_the_key_and_what_is_allowed(change, message):
    from dp_hev.errors import FieldError
    with pytest.raises(FieldError, match=message) as err:
        _small(**change)
    assert "\n" not in str(err.value)


def test_the_motor_block_checks_model_and_map_together(paper, tmp_path):
    base = tmp_path / "base.toml"
    cases = {
        '[motor]\nmodel = "map"\n': 'model = .map.: allowed with a \\[motor.map\\] table',
        '[motor]\nmodel = "mapp"\n': 'model = .mapp.: allowed "dq" or "map"',
        '[motor]\nfield_weakening = true\nmodel = "map"\n[motor.map]\nfile = "m.csv"\n':
            'field_weakening = True: allowed false with model = "map"',
        '[motor.map]\nfile = "m.csv"\n': 'map = .a table.: allowed only with model = "map"',
        '[motor]\nmodel = "map"\n[motor.map]\nfile = "m.txt"\n': r'\[motor.map\] file = .m.txt.: allowed a .csv or .mat file',
        '[motor]\nmodel = "map"\n[motor.map]\nfile = "none.csv"\n': "none.csv: map file not found",
    }
    write_map_csv(_small(), tmp_path / "m.csv")
    for text, message in cases.items():
        base.write_text('extends = "series-hev"\n' + text)
        with pytest.raises(InputError, match=message) as err:
            load_parameters(base)
        assert "\n" not in str(err.value)


def _bumpy(sampled):
    """The sampled map with random bumps in its loss: no longer convex in the torque (the kernels' node-by-node path)."""
    loss = np.asarray(sampled.loss_W)
    loss = loss * (1.0 + 0.3 * np.random.default_rng(9).random(loss.shape))
    return dataclasses.replace(sampled, loss_W=tuple(map(tuple, loss.tolist())))


@pytest.mark.parametrize("which", ["convex", "bumpy"])
def test_map_kernels_match_their_numpy_twins(paper, sampled, which):
    """dc_power_interval (bounds, end torques, codes) and the composed chain of a motor map: kernel = twin, for a
    convex loss (the kernel's bisection) and a bumpy one (every node visited)."""
    tmap = sampled if which == "convex" else _bumpy(sampled)
    assert tmap.braking_loss_convex() == (which == "convex")
    c = _with_map(paper, tmap).kernel_constants("ft")
    rng = np.random.default_rng(3)
    wm = rng.uniform(-10.0, 560.0, 2000)            # inside and outside the map's speeds (2000: the twin is brute force)
    pw = rng.uniform(-90e3, 90e3, 2000)
    got = np.array([kern.dc_power_interval(float(a), float(b), c) for a, b in zip(wm, pw)])
    want = ref.dc_power_interval(wm, pw, c)
    np.testing.assert_array_equal(got[:, 4], want[4])
    assert {0, 7, 8} <= set(want[4].tolist())
    ok = want[4] == 0
    for i in range(4):
        np.testing.assert_allclose(got[ok, i], want[i][ok], rtol=1e-12, atol=1e-9)
    # the composed chain: fuel and brake power where the battery takes a share of the interval
    ww = wm / 5.44
    fw = pw / (ww * c.wheel_radius_m)
    pb = rng.uniform(-15e3, 25e3, wm.size)
    got = np.array([kern.backward_chain(float(a), float(b), 5.44, float(p_), 0.65, c) for a, b, p_ in zip(ww, fw, pb)])
    want = ref.backward_chain(ww, fw, 5.44, pb, 0.65, c)
    np.testing.assert_array_equal(got[:, 3].astype(bool), want[3])
    ok = want[3]
    assert ok.sum() > 250 and (want[2][ok] < -1.0).sum() > 50          # many points brake, with the motor inside
    np.testing.assert_allclose(got[ok, 0], want[0][ok], rtol=1e-12, atol=1e-9)
    # the twin's torque is brute force on 20001 torques: exact within a linear piece, off by up to a sample's
    # width (0.012 N m, a few W of brake power) where its sample straddles a map node
    np.testing.assert_allclose(got[ok, 2], want[2][ok], rtol=1e-6, atol=5.0)
    assert np.mean(np.abs(got[ok, 2] - want[2][ok]) <= 1e-3) > 0.99


def test_the_sampled_map_is_the_dq_motor(paper, sampled):
    """The d-q motor sampled as a map gives the d-q kernels' least DC-link power (the fuel's) at random operating
    points, and the same feasibility except within a step of the voltage-limited envelope."""
    cq, cm = paper.kernel_constants("ft"), _with_map(paper, sampled).kernel_constants("ft")
    rng = np.random.default_rng(5)
    wm = rng.uniform(5.0, 500.0, 20000)
    pw = rng.uniform(-80e3, 80e3, 20000)
    a = ref.dc_power_interval(wm, pw, cq)
    b = ref.dc_power_interval(wm, pw, cm)
    differ = (a[4] == 0) != (b[4] == 0)
    assert differ.mean() < 1e-3
    assert np.all(wm[differ] > 400.0)                   # only near the top speed's steep envelope
    both = (a[4] == 0) & (b[4] == 0)
    np.testing.assert_allclose(b[0][both], a[0][both], rtol=2e-4, atol=2.0)
    # and its electrical power is the d-q motor's on the d-q efficiency figure's grid, wherever both convert
    from dp_hev.model.motor_map import motor_efficiency_map
    ed = motor_efficiency_map(paper, 60, 50, 450.0)
    w, t = np.meshgrid(ed.speed.values, ed.torque.values, indexing="ij")
    pe_map = np.array([kern.motor_map_electric_power(float(a), float(b), cm) for a, b in zip(w.ravel(), t.ravel())])
    pe_dq = np.array([kern.motor_electric_power(float(a), float(b), cq)[0] for a, b in zip(w.ravel(), t.ravel())])
    both = np.isfinite(ed.efficiency.values.ravel()) & np.isfinite(pe_map)
    assert both.mean() > 0.5
    np.testing.assert_allclose(pe_map[both], pe_dq[both], rtol=1e-3, atol=5.0)
    np.testing.assert_allclose(pe_map[both], ref.motor_map_electric_power(w.ravel(), t.ravel(), cm)[both], rtol=1e-12)


def test_an_efficiency_map_is_its_loss_at_the_nodes(paper, sampled):
    """An efficiency map and the loss map it stands for give the same kernels (the loss is what is interpolated)."""
    loss = np.asarray(sampled.loss_W)
    w = np.asarray(sampled.speed_rad_per_s)[:, None]
    t = np.asarray(sampled.torque_N_m)[None, :]
    pm = w * t
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = np.where(t > 0, pm / (pm + loss), (pm + loss) / pm)
    eta = np.where((t == 0) | (w == 0) | ~np.isfinite(eta) | (eta <= 0), 1.0, eta)
    keep = (t != 0) & (w != 0) & (np.abs(pm) > loss)           # where the efficiency says the loss
    eff = dataclasses.replace(sampled, loss_W=None, efficiency=tuple(map(tuple, eta.tolist())))
    np.testing.assert_allclose(eff.loss_grid()[keep], loss[keep], rtol=1e-9)
    assert np.all(eff.loss_grid()[(t == 0) | (w == 0)] == 0)


def test_a_map_file_beside_the_parameter_file_is_read_and_recorded(paper, tmp_path):
    """A long-format CSV (rpm and kW columns converted) and a MATLAB file (transposed grid) give the same map, and
    the merged set records the arrays."""
    m = _small()
    write_map_csv(m, tmp_path / "si.csv")
    lines = (tmp_path / "si.csv").read_text().splitlines()
    head = lines[0].split(",")
    rows = [list(map(float, r.split(","))) for r in lines[1:]]
    i_w, i_l = head.index("speed_rad_per_s"), head.index("loss_W")
    head[i_w], head[i_l] = "speed_rpm", "loss_kW"
    with open(tmp_path / "rpm.csv", "w") as fh:
        fh.write(",".join(head) + "\n")
        for r in rows:
            r[i_w] *= 30 / np.pi
            r[i_l] /= 1e3
            fh.write(",".join(repr(x) for x in r) + "\n")
    from scipy.io import savemat
    savemat(tmp_path / "m.mat", {"speed_rad_per_s": np.asarray(m.speed_rad_per_s), "torque_N_m": np.asarray(m.torque_N_m),
                                 "loss_W": np.asarray(m.loss_W).T, "torque_max_N_m": np.asarray(m.torque_max_N_m),
                                 "torque_min_N_m": np.asarray(m.torque_min_N_m)})
    for name in ("rpm.csv", "m.mat"):
        (tmp_path / "car.toml").write_text(f'extends = "series-hev"\n[motor]\nmodel = "map"\n[motor.map]\nfile = "{name}"\n')
        p = load_parameters(tmp_path / "car.toml")
        np.testing.assert_allclose(p.motor.map.loss_grid(), np.asarray(m.loss_W), rtol=1e-9)
        np.testing.assert_allclose(p.motor.map.speed_rad_per_s, m.speed_rad_per_s, rtol=1e-12, atol=1e-9)
        rec = p.to_dict()["motor"]
        assert rec["model"] == "map" and len(rec["map"]["loss_W"]) == 3 and "file" not in rec["map"]
        from dp_hev.model.parameters import parameters_from_dict
        assert parameters_from_dict(p.to_dict(), "record") == p
    # the paper's set records no motor model (its run identities unchanged)
    assert "model" not in paper.to_dict()["motor"]


def test_torque_scale_scales_the_machine_and_loss_scale_its_loss(paper, sampled):
    """``torque_scale = s``: the same speeds at s times the torque, the loss s times (Pe(w, sT) = s Pe(w, T)), so
    the DC-link interval at s times the wheel power is s times the interval; ``loss_scale`` raises the loss only.
    Both are set through ``ParameterSet.replace`` as ``motor.map.KEY`` (what a sweep varies)."""
    base = _with_map(paper, sampled)
    c1 = base.kernel_constants("ft")
    c2 = base.replace(**{"motor.map.torque_scale": 2.0}).kernel_constants("ft")
    cl = base.replace(**{"motor.map.loss_scale": 1.5}).kernel_constants("ft")
    rng = np.random.default_rng(11)
    wm = rng.uniform(10.0, 480.0, 3000)
    pw = rng.uniform(-60e3, 60e3, 3000)
    a = ref.dc_power_interval(wm, pw, c1)
    b = ref.dc_power_interval(wm, 2.0 * pw, c2)
    np.testing.assert_array_equal(a[4], b[4])
    ok = a[4] == 0
    np.testing.assert_allclose(b[0][ok], 2.0 * a[0][ok], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(b[2][ok], 2.0 * a[2][ok], rtol=1e-9, atol=1e-9)     # the torques, twice
    lossy = ref.dc_power_interval(wm, pw, cl)
    motoring = ok & (pw > 1e3)
    assert np.all(lossy[0][motoring] > a[0][motoring])
    with pytest.raises(InputError, match="torque_scale = 0.*\\(0, 10\\]"):
        base.replace(**{"motor.map.torque_scale": 0.0})
    with pytest.raises(InputError, match="has no table 'map'"):
        paper.replace(**{"motor.map.loss_scale": 1.2})
