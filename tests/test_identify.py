"""apt-identify fsm: FRF estimators, vector fitting, structured fit, Bouc-Wen, end to end on an unseen FSM."""

import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest

from apt_design.errors import ConfigError
from apt_design.identify.frf import frf_h1, frf_periodic
from apt_design.identify.fsm import identify_fsm
from apt_design.identify.hysteresis import bouc_wen_initial
from apt_design.identify.vectfit import foh_to_continuous, frf_of_ss, vector_fit
from apt_design.io import load_log, make_log
from apt_design.models import BoucWen, FSMModel, Mode, fsm_linear, load_fsm_model
from apt_design.sim import discretize_foh, excitation, generate_fsm_log, nrmse, predict

ROOT = Path(__file__).resolve().parents[1]
FS = 10_000.0


def test_foh_to_continuous_inverts_discretize_foh():
    G = fsm_linear(20, 600 * np.pi, 0.4, 1 / 2996, [Mode(800 * np.pi, 0.2, 900 * np.pi, 0.05)])
    Ad, Bd, Cd, Dd = discretize_foh(G.A, G.B, G.C, G.D, 1 / FS)
    A, B, C, D = foh_to_continuous(Ad, Bd, Cd, Dd, 1 / FS)
    f = np.logspace(0, 3.5, 50)
    np.testing.assert_allclose(frf_of_ss(A, B, C, D, f), frf_of_ss(G.A, G.B, G.C, G.D, f), rtol=1e-8)


def test_vector_fit_recovers_mimo_common_poles():
    # a 2x2 discrete system with 4 shared poles, fitted from its exact FRF
    A = np.diag([0.9, 0.7]).astype(float)
    A = np.block([[np.array([[0.95, 0.2], [-0.2, 0.95]]), np.zeros((2, 2))], [np.zeros((2, 2)), A]])
    B = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.5], [0.2, 1.0]])
    C = np.array([[1.0, 0.3, 0.5, 0.0], [0.0, 1.0, 0.2, 0.7]])
    D = np.array([[0.1, 0.0], [0.0, 0.05]])
    f = np.linspace(10, 4900, 300)
    G = frf_of_ss(A, B, C, D, f, 1 / FS)
    r = vector_fit(f, G, FS, 4)
    np.testing.assert_allclose(np.sort_complex(r.poles), np.sort_complex(np.linalg.eigvals(A)), atol=1e-9)
    assert r.rms_rel_error < 1e-9


def test_periodic_frf_is_exact_on_noiseless_data():
    G = control.ss(fsm_linear(20, 600 * np.pi, 0.4, 1 / 2996, [Mode(800 * np.pi, 0.2)]))
    m = FSMModel(G, ())
    period = 2000
    t = np.arange(4 * period) / FS
    logs = [make_log(t, u=u, y=predict(m, t, u).y[:, 0])
            for u in (excitation("multisine", t, 1.0, f0=5, f1=1000, periods=4, seed=s) for s in (1, 2))]
    fr = frf_periodic(logs, period)
    Ad, Bd, Cd, Dd = discretize_foh(G.A, G.B, G.C, G.D, 1 / FS)
    np.testing.assert_allclose(fr.G[:, 0, 0], frf_of_ss(Ad, Bd, Cd, Dd, fr.f, 1 / FS)[:, 0, 0], rtol=1e-6)


def test_mimo_periodic_frf_from_realizations():
    A = -np.diag([300.0, 500.0])
    G = control.ss(A, [[300.0, 0.0], [0.0, 500.0]], [[1.0, 0.5], [0.2, 1.0]], np.zeros((2, 2)))
    m = FSMModel(G, (), ("u1", "u2"), ("y1", "y2"))
    period = 1000
    t = np.arange(3 * period) / FS
    logs = []
    for s in (3, 4, 5):
        u = np.column_stack([excitation("multisine", t, 1.0, f0=10, f1=1000, periods=3, seed=s + k) for k in (0, 10)])
        logs.append(make_log(t, u=u, y=predict(m, t, u).y))
    fr = frf_periodic(logs, period)
    Ad, Bd, Cd, Dd = discretize_foh(G.A, G.B, G.C, G.D, 1 / FS)
    np.testing.assert_allclose(fr.G, frf_of_ss(Ad, Bd, Cd, Dd, fr.f, 1 / FS), rtol=1e-6, atol=1e-9)


def test_h1_frf_with_coherence():
    m = FSMModel(control.ss(fsm_linear(20, 600 * np.pi, 0.4, None)), ())
    lg = generate_fsm_log(m, "random", duration=4.0, amplitude=1.0, noise=0.01, f1=2000, seed=3)
    fr = frf_h1([lg])
    band = (fr.f > 20) & (fr.f < 800)
    true = frf_of_ss(*(np.asarray(x) for x in (m.linear.A, m.linear.B, m.linear.C, m.linear.D)), fr.f[band])
    assert np.median(np.abs(fr.G[band, 0, 0] / true[:, 0, 0] - 1)) < 0.02
    assert np.median(fr.coherence[band]) > 0.98


def test_bouc_wen_initialiser_is_close():
    true = BoucWen(1.2, -0.3, 0.03, -0.004)
    u = 30 * np.sin(np.linspace(0, 8 * np.pi, 8000)) * np.linspace(0.2, 1, 8000)
    init = bouc_wen_initial([u], [true.apply(u)])
    assert init.d == pytest.approx(1.2, abs=0.05) and init.beta == pytest.approx(0.03, rel=0.3)


@pytest.fixture(scope="module")
def unseen_fsm():
    """An FSM nobody tuned the identification on: other gains, a mode with zeros, other hysteresis."""
    G = fsm_linear(12.0, 2 * np.pi * 520, 0.5, 1 / 5000, [Mode(2 * np.pi * 700, 0.08, 2 * np.pi * 820, 0.04)])
    return FSMModel(G, (BoucWen(1.25, -0.3, 0.03, -0.004),), provenance={"source": "test: unseen FSM"})


def test_identify_unseen_fsm_predicts_held_out_logs(unseen_fsm):
    kw = dict(noise=0.01)
    train = [generate_fsm_log(unseen_fsm, "chirp", duration=2, amplitude=0.3, f0=1, f1=1500, seed=11, **kw),
             generate_fsm_log(unseen_fsm, "multisine", duration=2, amplitude=0.3, f0=1, f1=1500, periods=4,
                              seed=12, **kw),
             generate_fsm_log(unseen_fsm, "sine", duration=2, amplitude=40, freq=1, seed=13, **kw),
             generate_fsm_log(unseen_fsm, "am-sine", duration=3, amplitude=40, freq=3, seed=14, **kw)]
    held = [generate_fsm_log(unseen_fsm, "triangle", duration=1, amplitude=25, freq=2, seed=15, **kw),
            generate_fsm_log(unseen_fsm, "random", duration=1, amplitude=25, f1=20, seed=16, **kw),
            generate_fsm_log(unseen_fsm, "square", duration=0.5, amplitude=5, freq=4, seed=17, **kw)]
    res = identify_fsm(train)  # no order given
    for lg in held:
        assert 100 * nrmse(lg.y, predict(res.model, lg.t, lg.u).y) < 2.0  # held-out prediction within 2 %
    assert res.model.hysteresis and abs(res.model.hysteresis[0].d + res.model.hysteresis[0].alpha - 1) < 0.02


def test_identify_rejects_bad_sets(tmp_path):
    t = np.arange(5000) / FS
    sine = make_log(t, u=np.sin(2 * np.pi * 5 * t), y=np.sin(2 * np.pi * 5 * t), meta={})
    with pytest.raises(ConfigError, match="no broadband log"):
        identify_fsm([sine])
    short = make_log(t[:100], u=np.zeros(100), y=np.zeros(100))
    from apt_design.errors import LogError

    with pytest.raises(LogError, match="only 100 samples; identification needs at least 256"):
        identify_fsm([sine, short])


def test_identify_command_on_shipped_data(tmp_path):
    out = tmp_path / "fsm.json"
    exe = Path(sys.executable).parent
    r = subprocess.run([str(exe / "apt-identify"), "fsm", *(str(ROOT / "data" / f) for f in (
        "fsm_chirp_small.npz", "fsm_multisine_small.npz", "fsm_sine_1hz_50V.npz", "fsm_sine_10hz_50V.npz")),
        "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "factor form" in r.stdout and "Bouc-Wen" in r.stdout
    m = load_fsm_model(out)
    assert m.linear.nstates == 5 and "small-signal" in m.normalisation
    assert (tmp_path / "fsm_bode.png").exists() and (tmp_path / "fsm_hysteresis.png").exists()
    held = ROOT / "data" / "fsm_triangle_2hz_30V_holdout.npz"
    r = subprocess.run([str(exe / "apt-sim"), "predict", str(out), str(held), "-o", str(tmp_path / "p.npz")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    lg = load_log(held)
    assert 100 * nrmse(lg.y, np.load(tmp_path / "p.npz")["y"]) < 0.5  # the shipped logs' prediction within 0.5 %
    r = subprocess.run([str(exe / "apt-identify"), "fsm", str(held), "-o", str(tmp_path / "x.json")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "no broadband log" in r.stderr and not (tmp_path / "x.json").exists()


def _softening_logs():
    """A 2-input, 1-output plant whose 400 Hz mode softens 2 % per unit input RMS, probed by periodic
    multisines (2 periods of 2048 samples at 4 kHz, 4 realizations) at the levels 0.5, 1, 1.5."""
    import control

    from apt_design.io import make_log
    from apt_design.sim import excitation

    fs, per = 4000.0, 2048
    t = np.arange(2 * per) / fs

    def plant(level):
        wn = 2 * np.pi * 400.0 * (1 - 0.02 * level)
        G1 = control.tf([wn ** 2], [1, 2 * 0.02 * wn, wn ** 2])
        G2 = control.tf([0.5 * (2 * np.pi * 900) ** 2], [1, 2 * 0.03 * 2 * np.pi * 900, (2 * np.pi * 900) ** 2])
        return control.c2d(control.ss(control.tf([[G1.num[0][0], G2.num[0][0]]], [[G1.den[0][0], G2.den[0][0]]])),
                           1 / fs, "zoh")

    logs = {}
    for lv in (0.5, 1.0, 1.5):
        logs[lv] = []
        for seed in range(4):
            u = np.stack([excitation("multisine", t, 1.0, f0=20, f1=1500, periods=2, seed=10 * seed + k)
                          for k in range(2)], axis=1)
            u *= lv / np.sqrt(np.mean(u ** 2))
            y = np.asarray(control.forced_response(plant(lv), U=u.T).outputs).ravel()
            logs[lv].append(make_log(t, u, y, meta={"fs": fs, "period_samples": per}))
    return logs, per


def test_level_scheduled_model_recovers_a_softening_mode():
    # the scheduled fit must find the mode's shift and follow it on held-out records
    from apt_design.identify.scheduled import fit_level_scheduled, input_level
    from apt_design.sim import nrmse

    logs, per = _softening_logs()
    train = [lg for lv in logs for lg in logs[lv][:3]]
    m = fit_level_scheduled(train, 6)
    assert input_level(logs[1.0][3]) == pytest.approx(1.0, rel=1e-9)
    k = int(np.argmin(np.abs(m.s0.imag / (2 * np.pi) - 400.0)))
    # d(wn)/d(level) = −0.02·wn: the fitted shift of the mode's frequency within 10 %
    assert m.c[k].imag / (2 * np.pi) == pytest.approx(-0.02 * 400.0, rel=0.1)
    for lv in (0.5, 1.5):  # held-out realization at each end level
        lg = logs[lv][3]
        assert nrmse(lg.y[per:], m.simulate(lg)[per:]) < 0.02


def test_scheduled_commands_round_trip(tmp_path):
    import subprocess
    import sys

    from apt_design.identify.scheduled import load_scheduled_model
    from apt_design.io import save_log

    logs, per = _softening_logs()
    paths = []
    for lv, group in logs.items():
        for k, lg in enumerate(group):
            paths.append(save_log(tmp_path / f"l{lv}_{k}.npz", lg))
    exe = Path(sys.executable).parent
    r = subprocess.run([str(exe / "apt-identify"), "scheduled", *map(str, paths), "-o", str(tmp_path / "m.json"),
                        "--form", "per-input", "--candidates", "4,6"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "order" in r.stdout and "moving with the level" in r.stdout
    m, d = load_scheduled_model(tmp_path / "m.json")
    assert d["schema"] == "apt-design/level-scheduled-model/1" and len(m.levels) == 3
    r = subprocess.run([str(exe / "apt-sim"), "predict", str(tmp_path / "m.json"), str(paths[-1]), "-o",
                        str(tmp_path / "p.npz")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with np.load(tmp_path / "p.npz") as z:
        assert np.allclose(z["y"], m.simulate(logs[1.5][3])[:, 0])
    one = [str(p) for p in paths if "l1.0_" in p.name]
    r = subprocess.run([str(exe / "apt-identify"), "scheduled", *one, "-o", str(tmp_path / "x.json"), "--poles", "6",
                        "--form", "per-input"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "two or more excitation levels" in r.stderr and not (tmp_path / "x.json").exists()


def test_pure_noise_is_refused_not_identified():
    # pure noise must not be identified to a model with 100 % NRMSE and exit 0
    from apt_design.errors import LogError
    from apt_design.identify.fsm import identify_fsm
    from apt_design.io import make_log

    rng = np.random.default_rng(0)
    t = np.arange(20000) / 1e4
    logs = [make_log(t, u=0.5 * rng.standard_normal(t.size), y=rng.standard_normal(t.size), meta={"device": "fsm"})
            for _ in range(2)]
    with pytest.raises(LogError, match="holds no usable response to its input"):
        identify_fsm(logs)


def test_logs_at_several_levels_that_one_linear_model_misses_get_the_scheduled_hint():
    from apt_design.identify.fsm_result import level_hint
    from apt_design.io import make_log

    t = np.arange(2000) / 1e4
    rng = np.random.default_rng(0)
    logs = [make_log(t, u=a * rng.standard_normal(t.size), y=np.zeros(t.size)) for a in (0.1, 0.2, 0.3)]
    bb = [True, True, True]
    poor = [{"nrmse_pct": x} for x in (27.0, 9.0, 12.0)]
    good = [{"nrmse_pct": x} for x in (0.3, 0.2, 0.2)]
    hint = level_hint(logs, bb, poor)
    assert hint and "apt-identify scheduled" in hint and "27.0 %" in hint and "x3.0" in hint
    assert level_hint(logs, bb, good) is None  # a model that explains every level needs no hint
    same = [make_log(t, u=0.2 * rng.standard_normal(t.size), y=np.zeros(t.size)) for _ in range(3)]
    assert level_hint(same, bb, poor) is None  # one level: a poor fit is not the level's doing


@pytest.mark.parametrize("gains,hinted", [((1.0, 1.2, 1.4), True), ((1.0, 1.0, 1.0), False)])
def test_broadband_logs_whose_gain_changes_with_the_level_get_the_scheduled_hint(gains, hinted):
    # three multisine levels of a plant whose gain rises with the level (as the real CubeSpec FSM's, by 7.5 %
    # from 100 to 300 mV, here by 40 %): one linear model fits none of them well, and says which command can
    from apt_design.models import FSMModel, paper_sim_fsm
    from apt_design.sim import generate_fsm_log

    G = control.ss(paper_sim_fsm().linear)
    logs = [generate_fsm_log(FSMModel(g * G, ()), "multisine", duration=0.5, amplitude=a, f0=1, f1=1000,
                             noise=0.02, seed=k)
            for k, (a, g) in enumerate(zip((0.5, 1.0, 1.5), gains))]
    res = identify_fsm(logs, hysteresis=False)
    assert any("apt-identify scheduled" in w and "input levels" in w for w in res.warnings) == hinted, res.warnings


def test_prototype_shaped_fsm_of_issue_12():
    # the prototype's GL (docs/physics.md, FSM) scaled to 20 µrad/V with its Bouc-Wen, 0.05 µrad of
    # noise, the standard campaign; the identification of the time missed K·d·GL by 11.6 % (complex) between
    # 20 Hz and 1 kHz and the held-out logs by 1.6 % NRMSE
    from apt_design.models import paper_prototype_fsm
    from apt_design.sim.fsm_class import campaign_logs, held_out_scores, kdgl

    p = paper_prototype_fsm()
    k = 20.0 / float(np.real(p.linear(0)))
    m = FSMModel(control.ss(p.linear.A, p.linear.B, k * p.linear.C, k * p.linear.D), p.hysteresis)
    logs = campaign_logs(m, seed=7, noise=0.05)
    res = identify_fsm(logs.train)
    f = np.logspace(np.log10(20), 3, 200)
    assert np.max(np.abs(kdgl(res.model, f) / kdgl(m, f) - 1)) < 0.01
    assert all(got <= 2 * floor for got, floor in held_out_scores(res.model, logs))
