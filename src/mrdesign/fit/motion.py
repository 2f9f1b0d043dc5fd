"""The imposed motion of each test, estimated from its measured displacement (errors in variables).

A damper rig imposes a motion, usually a sinusoid; its sensors record it with noise (LVDT or encoder: µm noise,
quantisation, a zero offset), and a velocity signal, when there is one, is differentiated or measured with noise of
its own. Fed sample by sample into the Bouc–Wen model, that noise biases the identification: the hysteretic
variable z turns over a relative displacement of only A/z_max ≈ 20 µm (Spencer's set), so µm-level jitter of x
and ẋ − ẏ keeps knocking z off its branch, and the fit compensates with a much smaller α and γ (measured: α 30–42 %
low with 5 µm and 0.3 % noise). This module replaces the recorded x and ẋ by one smooth, mutually consistent
estimate of the motion the rig imposed, from x alone:

1. a periodic model, the mean plus K harmonics of a fundamental frequency ω, fitted to x by linear least squares,
   ω by a scalar search around the periodogram peak and K by the Bayesian information criterion (Schwarz 1978);
   ẋ is its exact derivative. It is used where its residual is at the noise level of x (it is not where the
   rig fades the motion in, or for a motion that is not periodic);
2. before the periodic part (the rig fading the motion in) a local polynomial of x (Savitzky–Golay, quartic,
   window an eighth of a period) and its derivative, blended smoothly into the periodic model;
3. a motion that is not periodic and broadband (random displacement, issue 22: its content reaches beyond 12
   times its spectral peak; otherwise the local polynomial of 2.) is the recorded
   x filtered only where it holds nothing but noise: its bandwidth is where its Welch spectrum falls to the
   noise floor of x, and a zero-phase (forward and backward) 4th-order Butterworth low-pass at twice that
   frequency removes the noise above it; ẋ is the derivative of the filtered x (Butterworth 1930; Welch 1967).

The measured ẋ column is not fed to the model (it is only checked against the estimate, which catches velocity
columns in other units); the force is then fitted as the output of the model driven by the estimated motion
(an output-error formulation).

References
----------
G. Schwarz, "Estimating the dimension of a model", Ann. Statist. 6(2) (1978) 461-464.
S. Butterworth, "On the theory of filter amplifiers", Wireless Engineer 7 (1930) 536-541.
P.D. Welch, "The use of fast Fourier transform for the estimation of power spectra", IEEE Trans. Audio
Electroacoust. 15(2) (1967) 70-73.
A. Savitzky, M.J.E. Golay, "Smoothing and differentiation of data by simplified least squares procedures",
Anal. Chem. 36(8) (1964) 1627-1639.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import butter, savgol_filter, sosfiltfilt, welch

MAX_HARMONICS = 15
VALID_NOISE_FACTOR = 4.0  # the periodic model holds where its windowed residual RMS is below this x the noise
SIGNAL_OVER_NOISE = 10.0  # a broadband record's content ends where its spectrum falls below this x the noise floor
BROADBAND_RATIO = 12.0  # a record whose content reaches this x its spectral peak is broadband
CUTOFF_OVER_BANDWIDTH = 2.0  # the low-pass cut-off of a broadband record, in units of its bandwidth


@dataclass(frozen=True)
class MotionEstimate:
    """A test's estimated motion.

    Attributes
    ----------
    x, xdot : ndarray
        Displacement [m] and velocity [m/s] at the sample times.
    method : str
        How they were obtained (for the report).
    frequency : float
        Fundamental frequency of the periodic model [Hz] (NaN if none).
    harmonics : int
        Number of harmonics of the periodic model (0 if none).
    noise_rms : float
        Noise of the measured x estimated from its second differences [m].
    residual_rms : float
        RMS of measured minus estimated x [m].
    periodic_from : float
        Time from which the periodic model is used [s] (NaN if not at all).
    """

    x: np.ndarray
    xdot: np.ndarray
    method: str
    frequency: float
    harmonics: int
    noise_rms: float
    residual_rms: float
    periodic_from: float


def noise_level(x) -> float:
    """Standard deviation of white noise on a smooth sampled signal from the MAD of its second differences [m].

    The second difference of white noise of variance σ² has variance 6σ²; the signal's own second difference
    (x'' Δt²) is negligible at rig sampling rates.
    """
    d = np.diff(np.asarray(x, dtype=float), 2)
    if d.size < 3:
        return 0.0
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(6.0))


def _design(t, omega, k):
    cols = [np.ones_like(t)]
    for j in range(1, k + 1):
        cols += [np.cos(j * omega * t), np.sin(j * omega * t)]
    return np.column_stack(cols)


def _normal(a, x):
    """Gram matrix and right-hand side of a least-squares problem (einsum: no multithreaded BLAS, which is slow
    for these tall, narrow matrices on a loaded machine)."""
    return np.einsum("ij,ik->jk", a, a), np.einsum("ij,i->j", a, x)


def _harmonic_fit(t, x, omega, k):
    """Least-squares coefficients and residual sum of squares of the mean plus k harmonics of omega."""
    a = _design(t, omega, k)
    gram, rhs = _normal(a, x)
    norm = np.sqrt(np.diag(gram))
    coef = np.linalg.solve(gram / np.outer(norm, norm), rhs / norm) / norm
    r = x - np.einsum("ij,j->i", a, coef)
    return coef, float(np.einsum("i,i->", r, r))


def _harmonic_eval(t, omega, coef):
    k = (coef.size - 1) // 2
    x = np.full_like(t, coef[0])
    xd = np.zeros_like(t)
    for j in range(1, k + 1):
        c, s = np.cos(j * omega * t), np.sin(j * omega * t)
        a, b = coef[2 * j - 1], coef[2 * j]
        x += a * c + b * s
        xd += j * omega * (b * c - a * s)
    return x, xd


def _fundamental(t, x):
    """Periodogram peak frequency [rad/s] of x (mean removed, Hann window, 8x zero padding)."""
    dt = float(np.mean(np.diff(t)))
    xc = (x - x.mean()) * np.hanning(x.size)
    n = 8 * x.size
    spec = np.abs(np.fft.rfft(xc, n))
    spec[0] = 0.0
    return 2 * np.pi * float(np.fft.rfftfreq(n, dt)[int(np.argmax(spec))])


def _local_polynomial(t, x, window):
    dt = float(np.mean(np.diff(t)))
    window = int(min(window, x.size - (1 - x.size % 2)))
    window += 1 - window % 2
    order = min(4, window - 1)
    return savgol_filter(x, window, order), savgol_filter(x, window, order, deriv=1, delta=dt)


def _windowed_rms(r, width):
    width = max(int(width), 1)
    kernel = np.ones(width) / width
    return np.sqrt(np.convolve(r**2, kernel, mode="same"))


def bandwidth(t, x) -> tuple:
    """Content bandwidth [Hz] of a record and the standard deviation [m] of its white noise.

    The noise floor is the median of the Welch spectrum over the top quarter of the band (above 3/4 of the Nyquist
    frequency, where a rig's motion has no content); the bandwidth is the highest frequency at which the spectrum
    stands ``SIGNAL_OVER_NOISE`` times above it. A one-sided density D of white noise is σ² = D / (2 Δt).
    """
    dt = float(np.median(np.diff(t)))
    freq, psd = welch(x - np.mean(x), fs=1.0 / dt, nperseg=min(x.size, 2048))
    floor = float(np.median(psd[freq >= 0.75 * freq[-1]]))
    above = np.flatnonzero(psd > SIGNAL_OVER_NOISE * floor)
    band = float(freq[above[-1]]) if above.size else float(freq[1])
    return band, float(np.sqrt(floor / (2.0 * dt)))


def broadband_motion(t, x) -> MotionEstimate:
    """The motion of a record that is not periodic: x zero-phase low-pass filtered above its bandwidth (twice
    it, 4th-order Butterworth forward and backward: no delay, the band passed unchanged), ẋ its derivative
    (fourth-order central differences, exact on the band-limited x to (ωΔt)⁴/30)."""
    dt = float(np.median(np.diff(t)))
    band, sigma = bandwidth(t, x)
    cutoff = CUTOFF_OVER_BANDWIDTH * band
    if cutoff < 0.45 / dt and x.size > 30:
        xf = sosfiltfilt(butter(4, cutoff, fs=1.0 / dt, output="sos"), x)
        how = (
            f"broadband: x zero-phase low-pass filtered at {cutoff:.4g} Hz (content to {band:.4g} Hz above "
            f"its noise of {1e6 * sigma:.3g} um), xdot its derivative"
        )
    else:
        xf = x
        how = "broadband: x as recorded (no noise above its content), xdot its derivative"
    uniform = np.ptp(np.diff(t)) <= 1e-6 * dt
    if uniform and x.size >= 5:
        xdf = savgol_filter(xf, 5, 4, deriv=1, delta=dt)
    else:
        xdf = np.gradient(xf, t)
    return MotionEstimate(xf, xdf, how, float("nan"), 0, sigma, float(np.sqrt(np.mean((x - xf) ** 2))), float("nan"))


def _not_periodic(t, x, omega0, samples_per_period, sigma) -> MotionEstimate:
    """A motion the periodic model does not hold for: broadband (content beyond ``BROADBAND_RATIO`` times the
    spectral peak) filtered only above its content; else (a sine faded in over much of a short test) the local
    polynomial of an eighth of a period."""
    band, _ = bandwidth(t, x)
    if band > BROADBAND_RATIO * omega0 / (2 * np.pi):
        return broadband_motion(t, x)
    xs, xds = _local_polynomial(t, x, max(11, int(samples_per_period / 8)))
    return MotionEstimate(
        xs,
        xds,
        "local polynomial (Savitzky-Golay) of x (not periodic)",
        float("nan"),
        0,
        sigma,
        float(np.sqrt(np.mean((x - xs) ** 2))),
        float("nan"),
    )


def estimate_motion(t, x) -> MotionEstimate:
    """Estimate the imposed motion of one test from its sampled displacement (see the module docstring).

    Parameters
    ----------
    t : ndarray
        Sample times [s], increasing.
    x : ndarray
        Measured displacement [m].

    Returns
    -------
    MotionEstimate
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    sigma = noise_level(x)
    tau = t - t[0]
    duration = float(tau[-1])
    omega0 = _fundamental(tau, x)
    periods = duration * omega0 / (2 * np.pi)
    samples_per_period = x.size / max(periods, 1e-12)
    if not (periods >= 1.5 and samples_per_period >= 20):
        return _not_periodic(t, x, omega0, samples_per_period, sigma)
    period = 2 * np.pi / omega0
    # fit on the part after the first period when there are enough periods (the rig may fade the motion in)
    region = tau >= (period if periods >= 2.5 else 0.0)
    bin_width = 2 * np.pi / duration
    kmax = int(max(1, min(MAX_HARMONICS, 0.4 * samples_per_period)))

    def rss(omega, k=3):
        return _harmonic_fit(tau[region], x[region], omega, min(k, kmax))[1]

    search = minimize_scalar(
        rss, bounds=(omega0 - bin_width, omega0 + bin_width), method="bounded", options={"xatol": 1e-7 * omega0}
    )
    omega = float(search.x)
    m = int(region.sum())
    # nested models: one Cholesky factor of the largest design's Gram matrix gives the residual of every smaller
    # one (the squared entries of L^-1 A^T x are the successive reductions of the residual)
    gram, rhs = _normal(_design(tau[region], omega, kmax), x[region])
    norm = np.sqrt(np.diag(gram))
    chol = np.linalg.cholesky(gram / np.outer(norm, norm) + 1e-13 * np.eye(norm.size))
    proj = np.linalg.solve(chol, rhs / norm) ** 2
    total = float(np.einsum("i,i->", x[region], x[region]))
    best = None
    for k in range(1, kmax + 1):
        r = max(total - float(np.sum(proj[: 2 * k + 1])), 1e-300)
        bic = m * np.log(r / m) + (2 * k + 2) * np.log(m)
        if best is None or bic < best[0]:
            best = (bic, k)
    assert best is not None  # kmax >= 1
    _, k = best
    omega = float(
        minimize_scalar(
            lambda w: _harmonic_fit(tau[region], x[region], w, k)[1],
            bounds=(omega - 0.25 * bin_width, omega + 0.25 * bin_width),
            method="bounded",
            options={"xatol": 1e-9 * omega},
        ).x
    )
    coef, _ = _harmonic_fit(tau[region], x[region], omega, k)
    xh, xdh = _harmonic_eval(tau, omega, coef)
    # where does the periodic model hold? windowed residual (an eighth of a period) against the noise of x
    width = max(5, int(samples_per_period / 8))
    steps = np.abs(np.diff(x))
    quantum = float(steps[steps > 1e-12 * float(np.ptp(x))].min()) if np.any(steps > 1e-12 * float(np.ptp(x))) else 0.0
    floor = max(sigma, quantum / np.sqrt(12.0), 1e-12 * float(np.ptp(x)))
    rms = _windowed_rms(x - xh, width)
    good = rms <= VALID_NOISE_FACTOR * floor + 1e-9 * float(np.ptp(x))
    bad = np.flatnonzero(~good)
    start = 0 if bad.size == 0 else int(bad[-1] + 1)
    if bad.size and (bad.size > 0.5 * x.size or start > 0.5 * x.size):
        return _not_periodic(t, x, omega0, samples_per_period, sigma)
    if start > 0:  # blend from the local polynomial into the periodic model over an eighth of a period
        xs, xds = _local_polynomial(t, x, max(11, int(samples_per_period / 8)))
        blend_end = min(x.size - 1, start + width)
        s = np.clip((tau - tau[start]) / max(tau[blend_end] - tau[start], 1e-12), 0.0, 1.0)
        w = 0.5 - 0.5 * np.cos(np.pi * s)
        dw = np.where((s > 0) & (s < 1), 0.5 * np.pi * np.sin(np.pi * s) / max(tau[blend_end] - tau[start], 1e-12), 0.0)
        x_est = (1 - w) * xs + w * xh
        xd_est = (1 - w) * xds + w * xdh + dw * (xh - xs)
        method = (
            f"periodic model ({k} harmonics of {omega / (2 * np.pi):.5g} Hz) from t = {t[start]:.4g} s, "
            "local polynomial (Savitzky-Golay) of x before"
        )
    else:
        x_est, xd_est = xh, xdh
        method = f"periodic model ({k} harmonics of {omega / (2 * np.pi):.5g} Hz) fitted to x"
    return MotionEstimate(
        x_est, xd_est, method, omega / (2 * np.pi), k, sigma, float(np.sqrt(np.mean((x - x_est) ** 2))), float(t[start])
    )
