"""Identification of the hybrid magnet: recovery within the standard errors, what the data
cannot determine, and data from another model."""

from __future__ import annotations

import numpy as np
import pytest

from magguide import default_params
from magguide.errors import ConfigError, DataError
from magguide.identify.magnet import ForceMap, identify_magnet, model
from magguide.model.magnet import HybridMagnet
from magguide.params import MU0

TRUE = {"pole_area": 1.1e-3, "remanence": 1.2, "coercivity": 850e3}
NOISE = 0.5  # N


@pytest.fixture(scope="module")
def truth():
    p = default_params().with_overrides({"magnet": TRUE})
    return p, HybridMagnet.from_params(p)


def _grid(gaps=7, currents=9):
    G, I = np.meshgrid(np.linspace(1.5e-3, 4.5e-3, gaps), np.linspace(-20.0, 20.0, currents))
    return G.ravel(), I.ravel()


def _force_map(mag, seed, noise=NOISE, gap=None, current=None, flux_noise=None):
    g, i = _grid() if gap is None else (gap, current)
    theta = 200 * i
    rng = np.random.default_rng(seed)
    F = mag.force(g, theta) + noise * rng.standard_normal(g.size)
    flux = None
    if flux_noise is not None:
        flux = mag.flux(g, theta) + flux_noise * rng.standard_normal(g.size)
    return ForceMap(g, i, F, flux)


def test_analytic_derivatives_equal_finite_differences():
    g, i = _grid()
    v = np.array([1.1e-3, 1.2, 850e3, 5e-3])
    _, _, dF, dphi = model(v, 200.0, g, i)
    for j in range(4):
        e = 1e-6
        up, dn = v.copy(), v.copy()
        up[j] *= np.exp(e)
        dn[j] *= np.exp(-e)
        for k, d in ((0, dF), (1, dphi)):
            fd = (model(up, 200.0, g, i)[k] - model(dn, 200.0, g, i)[k]) / (2 * e)
            assert np.abs(fd - d[:, j]).max() <= 1e-7 * np.abs(d[:, j]).max()


def test_model_is_the_simulations_magnet(truth):
    p, mag = truth
    g, i = _grid()
    v = np.array([p.magnet.pole_area, p.magnet.effective_remanence, p.magnet.coercivity, 5e-3])
    F, phi, _, _ = model(v, 200.0, g, i)
    assert np.abs(F - mag.force(g, 200 * i)).max() <= 1e-12 * F.max()
    assert np.abs(phi - mag.flux(g, 200 * i)).max() <= 1e-12 * phi.max()


def test_parameters_are_recovered_within_their_standard_errors(truth):
    """Monte Carlo over 60 noise draws: the errors / standard errors are standard normal."""
    _, mag = truth
    start = default_params()  # the fit starts from the defaults, 10 % off
    z = []
    for seed in range(60):
        res = identify_magnet(_force_map(mag, seed), start)
        z.append([(res.parameters[f"magnet.{k}"].value - v) / res.parameters[f"magnet.{k}"].std
                  for k, v in TRUE.items()])  # fmt: skip
    z = np.array(z)
    assert np.all(np.abs(z) < 4.5)
    assert np.all(np.abs(z.mean(axis=0)) < 0.45)  # 3.5 standard errors of a mean of 60
    assert np.all((z.std(axis=0) > 0.75) & (z.std(axis=0) < 1.3))
    assert res.not_identifiable == () and abs(res.rms_residual - NOISE) < 0.15
    assert not res.warnings


def test_remanence_is_reported_at_the_reference_temperature(truth):
    _, mag = truth
    hot = default_params().with_overrides({"magnet": {"temperature": 60.0}})
    res = identify_magnet(_force_map(mag, 1), hot)
    k = hot.magnet.effective_remanence / hot.magnet.remanence
    br = res.parameters["magnet.remanence"]
    assert abs(br.value * k - TRUE["remanence"]) < 4 * br.std * k
    assert "magnet.temperature" in res.fixed


def test_coercivity_and_height_only_as_a_product(truth):
    _, mag = truth
    keys = ("magnet.pole_area", "magnet.remanence", "magnet.coercivity", "magnet.height")
    res = identify_magnet(_force_map(mag, 2), default_params(), fit=keys)
    assert set(res.not_identifiable) == {"magnet.coercivity", "magnet.height"}
    assert set(res.parameters) == {"magnet.pole_area", "magnet.remanence"}
    assert any("product" in n for n in res.notes)
    assert "magnet.coercivity" not in res.to_dict()["parameters"]


def test_one_gap_cannot_separate_area_and_remanence_unless_the_flux_is_measured(truth):
    _, mag = truth
    i = np.linspace(-20.0, 20.0, 15)
    g = np.full(i.size, 3e-3)
    res = identify_magnet(_force_map(mag, 3, gap=g, current=i), default_params())
    assert set(res.not_identifiable) == {"magnet.pole_area", "magnet.remanence"}
    assert list(res.parameters) == ["magnet.coercivity"]
    hc = res.parameters["magnet.coercivity"]
    assert abs(hc.value - TRUE["coercivity"]) < 4 * hc.std
    with_flux = identify_magnet(
        _force_map(mag, 3, gap=g, current=i, flux_noise=1e-7), default_params()
    )
    assert with_flux.not_identifiable == ()
    for k, v in TRUE.items():
        e = with_flux.parameters[f"magnet.{k}"]
        assert abs(e.value - v) < 4 * e.std


def test_one_current_leaves_nothing_identifiable(truth):
    _, mag = truth
    g = np.linspace(1.5e-3, 4.5e-3, 12)
    res = identify_magnet(_force_map(mag, 4, gap=g, current=np.zeros(12)), default_params())
    assert res.parameters == {} and len(res.not_identifiable) == 3
    assert any("current" in n for n in res.notes)


def test_saturating_magnet_gives_a_large_residual_not_a_confident_answer(truth):
    """Data from an iron-saturating magnet (B = B_s·tanh(B_lin/B_s), B_s = 1 T)."""
    _, mag = truth
    g, i = _grid()
    b = mag.flux(g, 200 * i) / mag.pole_area
    phi = mag.pole_area * np.tanh(b / 1.0)
    F = phi**2 / (MU0 * mag.pole_area) + NOISE * np.random.default_rng(5).standard_normal(g.size)
    res = identify_magnet(ForceMap(g, i, F), default_params())
    assert res.rms_residual > 20 * NOISE
    assert res.warnings and "systematic" in res.warnings[0]
    clean = identify_magnet(_force_map(mag, 5), default_params())
    for k in TRUE:  # the standard errors widen with the residual
        assert res.parameters[f"magnet.{k}"].std > 10 * clean.parameters[f"magnet.{k}"].std


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("gap,current\n0.003,0\n", "missing column.*'force'"),
        ("gap,current,force\n0.003,0,449\n0.003,nan,449\n", "line 3, column 'current'.*finite"),
        ("gap,current,force\n0.003,0,449\n0.004,1,420\n0.002,2,600\n",
         "3 data point.*3 parameters"),
        ("gap [mm],current,force\n3,0,449\n", "in m, not mm"),
        ("gap,current,force\n0.003,0,abc\n", "'abc' is not a number"),
        ("gap,current,force\n0.003,0,449\n-0.001,1,420\n", "must be > 0 m"),
        ("", "empty file"),
    ],
)  # fmt: skip
def test_bad_input(tmp_path, text, message):
    path = tmp_path / "m.csv"
    path.write_text(text)
    with pytest.raises(DataError, match=message):
        identify_magnet(path)


def test_bad_request(tmp_path, truth):
    _, mag = truth
    with pytest.raises(ConfigError, match="--fit magnet.mass"):
        identify_magnet(_force_map(mag, 0), fit=("magnet.mass",))
    with pytest.raises(DataError, match="not found"):
        identify_magnet(tmp_path / "missing.csv")


def test_a_missing_or_unreadable_file_is_one_data_error_line(tmp_path):
    with pytest.raises(DataError) as info:
        identify_magnet(tmp_path / "none.csv")
    assert str(info.value) == f"{tmp_path / 'none.csv'}: file not found"
    with pytest.raises(DataError, match=r"^.*: cannot read: \[Errno \d+\] ") as info:
        identify_magnet(tmp_path)  # a folder
    assert str(info.value).startswith(f"{tmp_path}: cannot read: ")
