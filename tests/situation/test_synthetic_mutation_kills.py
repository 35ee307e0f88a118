"""Exact behaviour of ``sa_agents.situation.synthetic`` that its mutation run found unpinned.

The generators are checked three ways: documented properties exactly (shapes, dtypes, the
segment lengths down to the bounds themselves, the latent labels, the exact error messages);
independent checks (the situations replayed from the seed's documented draws, the dynamics
recovered from the output); and golden values.

The golden literals (switch times, label sequences, a handful of output values) were computed
once from the current code and pin each generator's exact stream for a fixed seed: the
benchmark and the detection tests depend on that stream, so a change to a generator must
update these literals deliberately.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from sa_agents.situation.synthetic import (
    dynamics_stream,
    random_covariance,
    realistic_series,
    switching_linear_system,
    switching_stream,
)

#: golden values to 12 digits. atol too: rng.multivariate_normal factors the covariance by
#: LAPACK's SVD, whose last bits depend on the BLAS kernel OpenBLAS picks for the CPU; on this
#: session's machine a value near 0 (-0.0434, X[1, 0]) came out 1.6e-13 = 3.8e-12 relative
#: from the golden one computed on another (CI at 0c35f9a failed on it)
GOLD = {"rtol": 1e-12, "atol": 1e-12}
NEED = "need n_situations >= 2 and n_segments >= 1"


def _runs(labels: np.ndarray) -> tuple[list[int], list[int]]:
    """(label of each run, length of each run) of a label sequence."""
    starts = [0, *(np.flatnonzero(np.diff(labels)) + 1).tolist(), len(labels)]
    return [int(labels[a]) for a in starts[:-1]], np.diff(starts).tolist()


# ------------------------------------------------------------------ random_covariance
def test_random_covariance_has_the_drawn_eigenvalues_times_scale_squared():
    """Q from the QR of a normal draw, eigenvalues uniform on [0.2, 1) * scale**2, replayed
    from the same seed; the default scale is 1. random_covariance 1 (default scale), 6."""
    for scale, kwargs in ((1.0, {}), (1.7, {"scale": 1.7})):
        C = random_covariance(np.random.default_rng(4), 5, **kwargs)
        ref = np.random.default_rng(4)
        Q, _ = np.linalg.qr(ref.normal(size=(5, 5)))
        eig = ref.uniform(0.2, 1.0, size=5) * scale**2
        assert C.shape == (5, 5)
        np.testing.assert_allclose(C, C.T, rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.linalg.eigvalsh(C), np.sort(eig), rtol=1e-12)
        np.testing.assert_allclose(C @ Q, Q * eig, rtol=0, atol=1e-14)


def test_random_covariance_golden_3x3():
    """Golden: the exact matrix for rng seed 0, d=3, default scale. random_covariance 1."""
    C = random_covariance(np.random.default_rng(0), 3)
    np.testing.assert_allclose(
        C,
        [
            [0.28186120214172433, 0.20948413220599535, 0.04738201754004458],
            [0.20948413220599538, 0.7770626934083718, -0.006442534255154142],
            [0.04738201754004458, -0.006442534255154141, 0.9440076869134626],
        ],
        **GOLD,
    )


# ------------------------------------------------------------------ switching_stream
@pytest.mark.parametrize(("n_situations", "n_segments"), [(1, 5), (0, 3), (3, 0), (1, 0), (2, -1)])
def test_switching_stream_rejects_too_few_situations_or_segments(n_situations, n_segments):
    """Either bad count alone raises, with the exact message. switching_stream 6, 11, 12, 13."""
    with pytest.raises(ValueError, match=f"^{re.escape(NEED)}$"):
        switching_stream(d=2, n_situations=n_situations, n_segments=n_segments)


def test_switching_stream_accepts_two_situations_and_one_segment():
    """The smallest accepted counts: 2 situations, 1 segment (no changepoint, still an int
    array). switching_stream 7, 8, 92, 94."""
    s = switching_stream(d=2, n_situations=2, n_segments=1, segment_length=(5, 5))
    assert s.X.shape == (5, 2)
    assert s.changepoints.shape == (0,)
    assert s.changepoints.dtype == np.dtype(int)
    assert s.means.shape == (2, 2)
    assert s.covariances.shape == (2, 2, 2)
    s = switching_stream(d=2, n_situations=2, n_segments=6, segment_length=(3, 4))
    assert len(s.changepoints) == 5
    assert set(s.labels.tolist()) == {0, 1}


def test_switching_stream_default_shape_and_golden_stream():
    """Defaults d=26, 4 situations, 12 segments of 60-140 rows, separation 1, seed 0. Golden:
    the exact switch times, segment labels and a few values. switching_stream 1, 3, 4, 5,
    26, 37, 47, 50, 56, 63, 66, 68, 83."""
    s = switching_stream()
    assert s.X.shape == (1098, 26)
    assert s.X.dtype == np.float64
    assert s.means.shape == (4, 26)
    assert s.covariances.shape == (4, 26, 26)
    assert s.changepoints.dtype == np.dtype(int)
    np.testing.assert_array_equal(
        s.changepoints, [83, 161, 259, 328, 415, 517, 653, 748, 817, 889, 959]
    )
    seg_labels, seg_lengths = _runs(s.labels)
    assert seg_labels == [3, 1, 2, 1, 0, 2, 3, 0, 2, 1, 2, 3]
    assert all(60 <= n <= 140 for n in seg_lengths)
    np.testing.assert_allclose(
        s.X[[0, 1, -1], :4],
        [
            [1.8864070515756626, 1.1154976269405443, -0.2759525799879955, 0.24406482696511533],
            [-0.043391089925544434, 1.4934152549709747, 0.38719442548488137, 0.1775277789727978],
            [2.166154041427913, 0.41856874458396676, 1.3305501563991418, -1.5246908560093733],
        ],
        **GOLD,
    )
    np.testing.assert_allclose(
        s.means[:, :3],
        [
            [0.1257302210933933, -0.1321048632913019, 0.6404226504432821],
            [-0.7434992493538084, -0.9217253762584194, -0.45772582566733916],
            [-0.004454133120083229, 0.6564749350763358, -1.2883614637495544],
            [0.049054613825311656, 2.002392583645255, 0.18851919251246557],
        ],
        **GOLD,
    )
    np.testing.assert_allclose(
        s.covariances[:, 0, :2],
        [
            [0.6437289071724748, 0.023829562575653326],
            [1.161528835471435, 0.2038485866045567],
            [0.19961226112580996, -0.011610109202163807],
            [1.042717096499564, -0.03428809066056864],
        ],
        **GOLD,
    )


def test_switching_stream_small_golden_with_a_sequence_seed():
    """Golden: seed 2, sequence_seed 5, 3 situations in 3 dims, 5 segments of 4-8 rows.
    switching_stream 19 (separation), 40 (sequence seed), 50, 56."""
    s = switching_stream(
        d=3,
        n_situations=3,
        n_segments=5,
        segment_length=(4, 8),
        separation=2.0,
        seed=2,
        sequence_seed=5,
    )
    np.testing.assert_array_equal(s.changepoints, [8, 13, 21, 26])
    assert _runs(s.labels) == ([2, 1, 2, 1, 0], [8, 5, 8, 5, 8])
    np.testing.assert_allclose(
        s.X[[0, -1]],
        [
            [-0.5797237505381287, 2.029590405010436, 0.4378622919714783],
            [0.14979527450426416, -1.7235814708391728, -0.5491308351370976],
        ],
        **GOLD,
    )
    np.testing.assert_allclose(
        s.means,
        [
            [0.37810676358706613, -1.0454968829614948, -0.8261270867837869],
            [-4.882934765279711, 3.599414765441804, 2.2883317440744575],
            [-0.6508456737356487, 1.547613173455323, 0.5624213395952985],
        ],
        **GOLD,
    )
    np.testing.assert_allclose(
        s.covariances[0],
        [
            [0.9479512122778684, -0.1005787397109515, 0.13731455608110033],
            [-0.10057873971095155, 1.173018074283224, -0.019576547930711646],
            [0.1373145560811003, -0.019576547930711643, 1.2053475025718734],
        ],
        **GOLD,
    )


def test_switching_stream_situations_are_the_seeds_documented_draws():
    """Replayed from the seed: means ~ N(0, separation^2), scales ~ U(0.6, 1.5), one
    random_covariance per scale. switching_stream 19, 26, 37, 83."""
    s = switching_stream(d=4, n_situations=3, n_segments=2, separation=2.5, seed=9)
    ref = np.random.default_rng(9)
    np.testing.assert_array_equal(s.means, 2.5 * ref.normal(size=(3, 4)))
    scales = ref.uniform(0.6, 1.5, size=3)
    np.testing.assert_array_equal(
        s.covariances, np.array([random_covariance(ref, 4, sc) for sc in scales])
    )


def test_switching_stream_sequence_seed_keeps_the_situations_and_is_reproducible():
    """sequence_seed changes only order, lengths and samples, reproducibly. switching_stream 40."""
    a = switching_stream(d=3, n_segments=4, seed=1, sequence_seed=3)
    b = switching_stream(d=3, n_segments=4, seed=1, sequence_seed=3)
    c = switching_stream(d=3, n_segments=4, seed=1)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.means, c.means)
    np.testing.assert_array_equal(a.covariances, c.covariances)
    assert a.X.shape != c.X.shape or not np.array_equal(a.X, c.X)


def test_switching_stream_segments_span_the_bounds_inclusive_and_never_repeat():
    """Every segment length lies in [lo, hi] with both bounds reached; a new segment never
    revisits the situation before it; changepoints are the segment starts after 0; all
    situations are visited. switching_stream 47, 63, 66, 68."""
    s = switching_stream(d=2, n_situations=4, n_segments=120, segment_length=(3, 5), seed=3)
    assert len(s.changepoints) == 119
    bounds = [0, *s.changepoints.tolist(), len(s.X)]
    lengths = np.diff(bounds)
    assert set(lengths.tolist()) == {3, 4, 5}
    seg_labels = [int(s.labels[a]) for a in bounds[:-1]]
    for a, b, k in zip(bounds[:-1], bounds[1:], seg_labels, strict=True):
        assert (s.labels[a:b] == k).all()
    assert all(x != y for x, y in zip(seg_labels, seg_labels[1:], strict=False))
    assert set(seg_labels) == {0, 1, 2, 3}


# ------------------------------------------------------------------ dynamics_stream
def test_dynamics_stream_default_golden_stream():
    """Defaults n=1500, 4 inputs, seed 0, segments 80-130, holds 15-40, noise 0.3. Golden: the
    exact situation sequence and run lengths and five rows. dynamics_stream 1, 2, 3, 4, 6, 31,
    32, 33, 46, 47, 48, 49, 52, 53, 54, 55, 58, 59, 60, 61, 62, 63, 64, 65, 68, 69, 72, 73, 74,
    75, 76, 79, 80, 81, 82, 84, 87, 88, 89."""
    ds = dynamics_stream()
    assert ds.X.shape == (1500, 7)
    assert ds.X.dtype == np.float64
    assert ds.labels.shape == (1500,)
    assert ds.labels.dtype == np.int64
    assert _runs(ds.labels) == (
        [0, 1, 2, 1, 0, 1, 0, 1, 0, 1, 2, 0, 1, 2, 0],
        [122, 80, 89, 115, 97, 129, 106, 128, 82, 116, 89, 82, 93, 115, 57],
    )
    np.testing.assert_allclose(
        ds.X[[0, 1, 2, 750, 1499]],
        [
            [
                -0.15573121010975838,
                1.6720453144256053,
                0.49392452324485203,
                -1.2824593170643197,
                1.7753278294436745,
                -0.1412387039398533,
                0.5166298243728586,
            ],
            [
                -0.6438361678964195,
                1.0938629621253584,
                0.2221980281102525,
                -1.7688479787138722,
                1.7765840022768074,
                -0.15850374372487666,
                -1.317271380561542,
            ],
            [
                -0.32984722576236747,
                0.9070720167106445,
                -0.009879972104956058,
                -1.234616441179415,
                1.305776271169817,
                -0.31986918357159017,
                0.7607610505875919,
            ],
            [
                -0.3316955687721015,
                0.25554789709257986,
                0.7617023460554577,
                4.381658587109751,
                0.22223611399269255,
                1.0011241171514884,
                -0.09742335299776952,
            ],
            [
                -0.31255826171421075,
                0.49579329112620457,
                1.352123106953108,
                -0.6829731918513283,
                1.162066460235343,
                -0.12517788199741703,
                -1.1431026367933974,
            ],
        ],
        **GOLD,
    )
    np.testing.assert_array_equal(dynamics_stream(seed=0).X, ds.X)


def test_dynamics_stream_small_golden_stream():
    """Golden: n=120, 2 inputs, seed 3, segments 20-30, holds 5-9, noise 0.5.
    dynamics_stream 31, 32, 33, 46, 47, 48, 49, 52, 53, 55, 58, 59, 60, 64, 68, 69, 73, 75."""
    ds = dynamics_stream(
        n=120, n_inputs=2, seed=3, segment_length=(20, 30), command_hold=(5, 9), noise=0.5
    )
    assert ds.X.shape == (120, 5)
    assert _runs(ds.labels) == ([0, 1, 0, 1, 2], [28, 28, 28, 23, 13])
    np.testing.assert_allclose(
        ds.X[[0, 1, 5, 60, 119]],
        [
            [
                -5.281660944466743,
                0.700402905818424,
                3.1652050101660563,
                0.2719462592514197,
                0.44387300624657344,
            ],
            [
                -5.176009211555293,
                0.23020185470738241,
                2.4253064842171432,
                1.8876120922421329,
                -0.9426529166182747,
            ],
            [
                -1.1915090756658644,
                -2.1818671843822526,
                -1.1020930543270548,
                0.10242415499953475,
                -0.03202569059951777,
            ],
            [
                -1.2562828243484656,
                0.5688264691455882,
                1.5654369613025025,
                0.5578204417745831,
                1.0902313512146344,
            ],
            [
                -0.1122023615281634,
                2.281324041149462,
                1.6860160526330532,
                -0.6640399690996971,
                0.446480673727825,
            ],
        ],
        **GOLD,
    )


def test_dynamics_stream_coef_is_the_fixed_robot_for_every_seed():
    """coef is B = 0.5 * N(0, 1) from the fixed seed 123, the same for every data seed; the
    offsets are the three documented ones. dynamics_stream 8, 10, 11, 13, 90."""
    for n_inputs in (4, 3):
        ref = np.random.default_rng(123).normal(size=(n_inputs, 2)) * 0.5
        for seed in (0, 5):
            ds = dynamics_stream(n=40, n_inputs=n_inputs, seed=seed)
            np.testing.assert_array_equal(ds.coef, ref)
            np.testing.assert_array_equal(ds.offsets, [[0.0, 0.0], [1.0, 0.0], [0.0, -1.0]])
    np.testing.assert_allclose(
        dynamics_stream(n=10).coef,
        [
            [-0.49456067517392543, -0.1838933257339416],
            [0.6439626306446243, 0.0969872095663066],
            [0.46011544981992847, 0.28855189562862565],
            [-0.31823182318549026, 0.27097611020514667],
        ],
        **GOLD,
    )


def test_dynamics_stream_y_is_the_stated_dynamics_plus_noise_of_the_stated_size():
    """Independent check over the default stream: y - B^T z - c_k is white noise of sd
    ``noise`` in both entries, and the last entry is unit noise. dynamics_stream 4, 80, 81."""
    for noise, kwargs in ((0.3, {}), (0.7, {"noise": 0.7})):
        ds = dynamics_stream(**kwargs)
        Z, Y, last = ds.X[:, :4], ds.X[:, 4:6], ds.X[:, 6]
        resid = Y - Z @ ds.coef - ds.offsets[ds.labels]
        assert np.abs(resid.std(axis=0) / noise - 1).max() < 0.06
        assert np.abs(resid.mean(axis=0)).max() < 4 * noise / np.sqrt(1500)
        assert abs(last.std() - 1) < 0.06


def test_dynamics_stream_situations_switch_to_another_of_three():
    """Three situations, each run a whole segment of 80-129 rows (the last one cut by n),
    never followed by itself. dynamics_stream 68, 72, 73, 74, 76."""
    labels, lengths = _runs(dynamics_stream(n=3000, seed=2).labels)
    assert set(labels) == {0, 1, 2}
    assert labels[0] == 0
    assert all(80 <= n <= 129 for n in lengths[:-1])
    assert 1 <= lengths[-1] <= 129


def test_dynamics_stream_emits_no_warning():
    """Generating a stream warns about nothing (a deprecated numpy call would).
    dynamics_stream 35."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = dynamics_stream(n=30, n_inputs=2)
    assert ds.X.shape == (30, 5)


# ------------------------------------------------------------------ switching_linear_system
def test_switching_linear_system_default_golden_stream():
    """Defaults n=3000, 4 inputs, q=2, 3 regimes, segments 30-90, episodes of 400, noise 0.2,
    offset 1, seed 0, system_seed 7. Golden: the first ten runs and four rows.
    switching_linear_system 7, 8, 9, 13, 15, 17, 19, 23, 24, 26, 29, 34, 39, 42, 44, 58, 60,
    65, 66, 69, 85, 94, 96, 98."""
    s = switching_linear_system()
    assert s.X.shape == (3000, 6)
    assert s.X.dtype == np.float64
    assert s.labels.dtype == np.int64
    assert s.n_inputs == 4
    np.testing.assert_array_equal(s.episodes, np.arange(3000) // 400)
    labels, lengths = _runs(s.labels)
    assert len(lengths) == 50
    assert labels[:10] == [2, 1, 2, 0, 1, 0, 2, 1, 0, 1]
    assert lengths[:10] == [68, 46, 32, 30, 78, 84, 135, 62, 86, 78]
    np.testing.assert_allclose(
        s.X[[0, 1, 1500, 2999]],
        [
            [
                0.6564749350763358,
                -1.2883614637495544,
                0.39512206018200824,
                0.42986369482223,
                0.43392593081695113,
                1.7206094525725386,
            ],
            [
                0.6960427239628685,
                -1.184117966757189,
                -0.6617025720390349,
                -0.43643524714322124,
                0.5875252039736614,
                1.918366579016559,
            ],
            [
                -0.9170328390536499,
                0.9065842674290061,
                -1.4470634859754008,
                -0.07099382347031884,
                1.0772057774038626,
                -0.6142069528832608,
            ],
            [
                -0.6564847532153072,
                0.51352553522703,
                0.9732517614186191,
                1.2166921163741269,
                0.3628671356427483,
                -0.7320779481452162,
            ],
        ],
        **GOLD,
    )


def test_switching_linear_system_small_golden_with_episode_restarts():
    """Golden: n=200, 2 inputs, q=1, episodes of 70 (restarts at 70 and 140 cut a run),
    segments 10-20, noise 0.5, offset 2, seed 5, system_seed 9.
    switching_linear_system 13, 15, 17, 19, 23, 24, 26, 29, 34, 39, 42, 44, 58, 60, 65, 66, 69,
    85, 94, 96, 98."""
    s = switching_linear_system(
        n=200,
        n_inputs=2,
        q=1,
        n_regimes=3,
        segment_length=(10, 20),
        episode_length=70,
        noise=0.5,
        offset=2.0,
        seed=5,
        system_seed=9,
    )
    assert s.X.shape == (200, 3)
    assert s.n_inputs == 2
    np.testing.assert_array_equal(s.episodes, np.arange(200) // 70)
    assert _runs(s.labels) == (
        [2, 0, 1, 0, 2, 0, 2, 0, 1, 2, 0, 2, 0, 1, 2],
        [18, 18, 15, 12, 7, 13, 14, 10, 10, 19, 4, 12, 14, 19, 15],
    )
    np.testing.assert_allclose(
        s.X[[0, 1, 70, 140, 199]],
        [
            [-1.7321348424395848, -0.08369619281702581, -0.6805780810664351],
            [-1.1632259734447485, -0.6292880940615545, -0.7527562581993059],
            [-0.7920686954195238, -0.25361734037936806, -1.356869381608609],
            [0.15875269513992676, 0.7457794743624686, -2.340490667661579],
            [-0.466388093105908, -0.19208732917753973, -1.7115121797594621],
        ],
        **GOLD,
    )


def test_switching_linear_system_regimes_have_the_stated_structure():
    """Independent check: per regime, least squares of y on [z, 1] gives an offset of norm
    ``offset``, a slope within about 3 * 0.1 of the shared one, and a residual sd in
    [0.7, 1.4] * noise. switching_linear_system 7, 17, 19, 23, 24, 26, 29, 42."""
    for offset, kwargs in ((1.0, {}), (3.0, {"offset": 3.0, "noise": 0.1})):
        noise = kwargs.get("noise", 0.2)
        s = switching_linear_system(n=6000, **kwargs)
        Z, Y = s.X[:, :4], s.X[:, 4:]
        slopes = []
        for k in range(3):
            m = s.labels == k
            A = np.hstack([Z[m], np.ones((m.sum(), 1))])
            W, *_ = np.linalg.lstsq(A, Y[m], rcond=None)
            sd = (Y[m] - A @ W).std(axis=0)
            assert abs(np.linalg.norm(W[4]) / offset - 1) < 0.03
            assert (sd > 0.7 * noise * 0.95).all() and (sd < 1.4 * noise * 1.05).all()
            slopes.append(W[:4])
        slopes = np.array(slopes)
        assert np.abs(slopes - slopes.mean(axis=0)).max() < 0.35


def test_switching_linear_system_segments_span_the_half_open_bounds_and_never_repeat():
    """Within an episode a regime lasts ``segment_length[0]`` to ``segment_length[1] - 1``
    rows (both reached) and switches to another one; every regime is visited.
    switching_linear_system 65, 66."""
    s = switching_linear_system(n=2000, segment_length=(2, 5), episode_length=2000, seed=1)
    labels, lengths = _runs(s.labels)
    assert set(lengths[:-1]) == {2, 3, 4}
    assert 1 <= lengths[-1] <= 4
    assert set(labels) == {0, 1, 2}


def test_switching_linear_system_is_reproducible_for_a_seed():
    """The same seeds give the same rows; the data seed changes only the data.
    switching_linear_system 8, 44."""
    a = switching_linear_system(n=100)
    np.testing.assert_array_equal(a.X, switching_linear_system(n=100, seed=0).X)
    np.testing.assert_array_equal(a.labels, switching_linear_system(n=100, seed=0).labels)
    assert not np.array_equal(a.X, switching_linear_system(n=100, seed=1).X)


# ------------------------------------------------------------------ realistic_series
def test_realistic_series_levels_golden():
    """Golden (default seed 0): the exact gaps (six runs of 5 NaN) and a few values; the
    name and the true changepoints. realistic_series 1, 85."""
    r = realistic_series("levels")
    assert r.name == "levels"
    assert r.changepoints == [150, 320, 400, 610, 780]
    assert r.y.shape == (1000,)
    gaps = np.flatnonzero(np.isnan(r.y))
    np.testing.assert_array_equal(
        gaps, np.concatenate([np.arange(g, g + 5) for g in (75, 334, 429, 610, 644, 902)])
    )
    np.testing.assert_allclose(
        r.y[[0, 1, 27, 28, 29, 99]],
        [
            0.07587465572570505,
            0.07798863155180022,
            -0.43229777072056613,
            -0.5548279414753465,
            1.0923605659926854,
            0.2653862098000337,
        ],
        **GOLD,
    )
    np.testing.assert_allclose(
        r.y[[150, 151, 500, 999]],
        [3.2884156046594923, 2.800133923015132, 1.9328447280257048, 0.6312674677479437],
        **GOLD,
    )


def test_realistic_series_nile_golden():
    """Golden (default seed 0): 100 values, 1100 + noise before year 28 and 850 + noise from
    it, sd 125, year 84 missing; changepoints [28]. realistic_series 1, 92-111, 113-117,
    120-126."""
    r = realistic_series("nile")
    assert r.name == "nile"
    assert r.changepoints == [28]
    assert r.y.shape == (100,)
    assert r.y.dtype == np.float64
    np.testing.assert_array_equal(np.flatnonzero(np.isnan(r.y)), [84])
    np.testing.assert_allclose(
        r.y[[0, 1, 27, 28, 29, 99]],
        [
            1115.7162776366742,
            1083.4868920885872,
            984.7843279676975,
            792.7842717915826,
            877.5243904337561,
            674.8099731353216,
        ],
        **GOLD,
    )


def test_realistic_series_nile_is_the_two_levels_plus_noise_replayed():
    """Independent replay for a few seeds: where(year < 28, 1100, 850) + 125 * N(0, 1), then
    one year drawn from [40, 90) set missing. realistic_series 95-111, 113-119."""
    for seed in (0, 1, 7):
        r = realistic_series("nile", seed=seed)
        ref = np.random.default_rng(seed)
        y = np.where(np.arange(100) < 28, 1100.0, 850.0) + 125.0 * ref.normal(size=100)
        y[int(ref.integers(40, 90))] = np.nan
        np.testing.assert_array_equal(r.y, y)


def test_realistic_series_nile_missing_year_spans_40_to_89():
    """Over many seeds the missing year takes exactly every value in [40, 89], one a series.
    realistic_series 114-119."""
    years = []
    for seed in range(600):
        missing = np.flatnonzero(np.isnan(realistic_series("nile", seed=seed).y))
        assert len(missing) == 1
        years.append(int(missing[0]))
    assert set(years) == set(range(40, 90))


def test_realistic_series_trend_keeps_its_name_and_changepoints():
    """The trend series names itself and its three slope changes. realistic_series 170."""
    r = realistic_series("trend")
    assert r.name == "trend"
    assert r.changepoints == [120, 260, 390]
    assert r.y.shape == (500,)
    np.testing.assert_array_equal(
        np.flatnonzero(np.isnan(r.y)),
        [11, 88, 96, 145, 189, 265, 269, 301, 324, 338, 343, 409, 423, 488],
    )
    np.testing.assert_allclose(
        r.y[[0, 1, 27, 28, 29, 99]],
        [
            0.038859533164008996,
            0.029614037088309217,
            0.3902552684696765,
            0.42646876038473747,
            0.5562636487128763,
            1.6799373800929804,
        ],
        **GOLD,
    )


def test_realistic_series_rejects_an_unknown_kind_naming_the_choices():
    """An unknown kind (including a wrongly cased one) raises with the exact message."""
    for kind in ("NILE", "bogus"):
        with pytest.raises(
            ValueError,
            match=re.escape(f"unknown series kind {kind!r}; choose levels, nile or trend"),
        ):
            realistic_series(kind)
