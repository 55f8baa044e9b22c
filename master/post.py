"""Post-processing of co-simulation results: filters, statistics, fits, spectra, plots, files.

Everything here takes plain numpy arrays (time ``t`` in s, forces in N, displacements in m)
and never touches an FMU or a simulation core, so it can be applied to any record, including
one read back from CSV.

Definitions used throughout
---------------------------
* Samples are uniform: ``t[k] = t[0] + k dt``. Statistics are *sample* statistics (each sample
  has weight 1), which on a uniform grid equal the time averages of the sampled signal.
* An analysis window ``(t0, t1)`` is half-open: it holds the samples with ``t0 <= t < t1``,
  compared with a tolerance of ``1e-6 dt`` so that round-off in ``t`` neither adds nor drops a
  sample. A window of whole periods therefore holds whole periods of samples.
* Contact-force statistics (EN 50318 practice)::

      mean      F_m   = (1/N) sum F_k
      std       sigma = sqrt((1/N) sum (F_k - F_m)^2)       (population std, ddof = 0)
      stat_max        = F_m + 3 sigma
      stat_min        = F_m - 3 sigma
      max, min        = largest, smallest sample
      loss_percent    = 100 * #{k : F_raw,k <= 0} / N        (contact loss)

  Contact loss is a physical event of the *unfiltered* force (the unilateral contact spring
  is slack), so ``loss_percent`` is always counted on the raw force, also in the statistics of
  the filtered force: the 0-20 Hz filter smooths short losses away and can dip below zero
  where the raw force never did.
* Fit (thesis eq. 4.1, with its denominator corrected, see VALIDATION.md section 1)::

      fit = 1 - ||x - x_ref||^2 / ||x_ref - mean(x_ref)||^2      (1 = perfect, -inf = bad)

* The low-pass filter is a Butterworth filter run forwards and backwards (zero phase), the
  "zero phase distortion low-pass filter" of thesis section 4.1 at the 0-20 Hz range of
  interest.
* EN 50318:2002 acceptance ranges of the reference model at 250 and 300 km/h are in
  ``EN50318_RANGES`` (VALIDATION.md section 2).

Plots are drawn with matplotlib's object-oriented API on an Agg canvas (``Figure`` +
``FigureCanvasAgg``): no pyplot state, no global backend switch, nothing left open. Files are
plain CSV with a header line of column names and full-precision floats (``%.17g``, which
reads back to the same double bit for bit).
"""

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "EN50318_RANGES",
    "TimeseriesWriter",
    "contact_statistics",
    "en50318_assess",
    "fit",
    "force_statistics",
    "format_assessment_table",
    "lowpass",
    "plot_contact_force",
    "plot_fit_over_time",
    "plot_overlay",
    "plot_psd",
    "plot_wires",
    "psd",
    "psd_peaks",
    "read_timeseries_csv",
    "write_timeseries_csv",
]

PathLike = str | os.PathLike[str]

# Relative tolerance (in units of dt) for time comparisons: uniformity check, window edges.
_TIME_RTOL = 1e-6


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------
def _as_1d_finite(x: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name} has {int(bad.sum())} non-finite sample(s) (first at index {k}: {a[k]}); "
            "remove or repair them before post-processing"
        )
    return a


def _check_dt(dt: float) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be a finite time step > 0 s, got dt={dt}")
    return dt


def _uniform_dt(t: NDArray[np.float64]) -> float:
    """Time step of a uniform, strictly increasing grid; ValueError otherwise."""
    if t.size < 2:
        raise ValueError(f"t must have at least 2 samples, got {t.size}")
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not dt > 0.0:
        raise ValueError(f"t must be strictly increasing, median step is {dt} s")
    dev = float(np.max(np.abs(steps - dt)))
    if dev > _TIME_RTOL * dt:
        raise ValueError(
            f"t is not uniform: a step deviates by {dev:.3g} s from dt={dt:.6g} s "
            f"(allowed {_TIME_RTOL:g} dt); statistics here are defined on uniform samples, "
            "resample the record first"
        )
    return dt


def _window_mask(
    t: NDArray[np.float64], dt: float, window: tuple[float, float] | None
) -> NDArray[np.bool_]:
    """Samples with t0 <= t < t1 (half-open, tolerance 1e-6 dt); ValueError if outside/empty."""
    if window is None:
        return np.ones(t.shape, dtype=bool)
    try:
        t0, t1 = (float(w) for w in window)
    except (TypeError, ValueError):
        raise ValueError(f"window must be a pair (t0, t1) in s, got {window!r}") from None
    tol = _TIME_RTOL * dt
    t_end = float(t[-1]) + dt  # the last sample stands for [t[-1], t[-1] + dt)
    if not t1 > t0:
        raise ValueError(f"window ({t0}, {t1}) s is empty: need t0 < t1")
    if t0 < t[0] - tol or t1 > t_end + tol:
        raise ValueError(
            f"window ({t0}, {t1}) s lies outside the record [{t[0]}, {t_end}) s "
            f"(samples t[0]={t[0]} .. t[-1]={t[-1]}, dt={dt}); choose t0 >= {t[0]} and "
            f"t1 <= {t_end}"
        )
    mask = (t >= t0 - tol) & (t < t1 - tol)
    if not mask.any():
        raise ValueError(
            f"window ({t0}, {t1}) s holds no sample of the record (dt={dt} s); widen it"
        )
    return mask


# --------------------------------------------------------------------------------------------
# 1. Zero-phase low-pass filter
# --------------------------------------------------------------------------------------------
def lowpass(
    signal: ArrayLike, dt: float, cutoff_hz: float = 20.0, order: int = 4
) -> NDArray[np.float64]:
    """Zero-phase Butterworth low-pass filter of a uniformly sampled signal.

    A digital Butterworth filter of ``order`` with its -3 dB frequency at ``cutoff_hz``
    (``scipy.signal.butter(order, cutoff_hz, fs=1/dt, output="sos")``) is applied forwards and
    backwards with ``scipy.signal.sosfiltfilt`` (odd-extension padding of ``3 (2 n_sos + 1)``
    samples at each end). The phase is exactly zero and the magnitude response is the square
    of the single-pass one::

        |H_eff(f)| = |H(f)|^2 = 1 / (1 + (f / f_c)^(2 order))

    i.e. -6.02 dB (not -3 dB) at ``cutoff_hz``, flat in the pass band and a roll-off of
    ``2 order * 20`` dB/decade (160 dB/decade for the default order 4, the slope of an
    8th-order filter). For f_c = 20 Hz and order 4: 2 Hz is passed to within 1e-8, 40 Hz is
    attenuated by 48 dB, 100 Hz by 112 dB.

    The filter's start-up transient (a few tenths of a second at 20 Hz) spoils the first and
    last samples: filter the whole record and analyse a window away from its ends (see
    ``contact_statistics``).

    Raises ValueError for a non-positive dt, a cutoff not in (0, 1/(2 dt)), an order < 1,
    non-finite samples and a signal no longer than the filter's padding.
    """
    from scipy.signal import butter, sosfiltfilt

    x = _as_1d_finite(signal, "lowpass: signal")
    dt = _check_dt(dt)
    nyquist = 0.5 / dt
    cutoff_hz = float(cutoff_hz)
    if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
        raise ValueError(f"lowpass: cutoff_hz must be > 0 Hz, got {cutoff_hz}")
    if cutoff_hz >= nyquist:
        raise ValueError(
            f"lowpass: cutoff_hz={cutoff_hz} Hz is at or above the Nyquist frequency "
            f"1/(2 dt) = {nyquist:.6g} Hz for dt={dt} s; choose a cutoff below {nyquist:.6g} Hz "
            "or sample with a smaller dt"
        )
    if int(order) != order or order < 1:
        raise ValueError(f"lowpass: order must be an integer >= 1, got {order}")
    order = int(order)
    sos = butter(order, cutoff_hz, btype="low", fs=1.0 / dt, output="sos")
    # sosfiltfilt's default padding; a signal must be strictly longer than it.
    n_zeros = min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    padlen = 3 * (2 * len(sos) + 1 - n_zeros)
    if x.size <= padlen:
        raise ValueError(
            f"lowpass: signal has {x.size} samples, the zero-phase filter of order {order} "
            f"needs more than {padlen} (its edge padding); pass a longer record or a lower order"
        )
    return sosfiltfilt(sos, x)


# --------------------------------------------------------------------------------------------
# 2. Contact-force statistics
# --------------------------------------------------------------------------------------------
def force_statistics(
    force: ArrayLike,
    t: ArrayLike,
    window: tuple[float, float] | None = None,
    loss_force: ArrayLike | None = None,
) -> dict[str, float]:
    """Sample statistics of a force over an analysis window of a uniform record.

    Over the N samples with ``t0 <= t < t1`` (``window=None``: the whole record)::

        mean = (1/N) sum F_k               std = sqrt((1/N) sum (F_k - mean)^2)   (ddof = 0)
        max, min = extreme samples         stat_max = mean + 3 std,  stat_min = mean - 3 std
        loss_percent = 100 * #{k : L_k <= 0} / N

    where ``L = loss_force`` if given, else ``L = force``. Contact loss is an event of the raw
    (unfiltered) force: when ``force`` is a filtered force, pass the raw force as
    ``loss_force`` (``contact_statistics`` does).

    Returns a dict with the float keys ``mean, std, max, min, stat_max, stat_min,
    loss_percent``. Raises ValueError for mismatched shapes, non-finite samples, a non-uniform
    ``t``, and a window outside the record or holding no sample.
    """
    f = _as_1d_finite(force, "force_statistics: force")
    tt = _as_1d_finite(t, "force_statistics: t")
    if tt.shape != f.shape:
        raise ValueError(f"force has shape {f.shape} but t has shape {tt.shape}")
    if loss_force is None:
        loss = f
    else:
        loss = _as_1d_finite(loss_force, "force_statistics: loss_force")
        if loss.shape != f.shape:
            raise ValueError(f"loss_force has shape {loss.shape} but force has shape {f.shape}")
    dt = _uniform_dt(tt)
    mask = _window_mask(tt, dt, window)
    fw = f[mask]
    mean = float(np.mean(fw))
    std = float(np.std(fw))
    return {
        "mean": mean,
        "std": std,
        "max": float(np.max(fw)),
        "min": float(np.min(fw)),
        "stat_max": mean + 3.0 * std,
        "stat_min": mean - 3.0 * std,
        "loss_percent": 100.0 * int(np.count_nonzero(loss[mask] <= 0.0)) / fw.size,
    }


def contact_statistics(
    raw_force: ArrayLike,
    t: ArrayLike,
    dt: float,
    window: tuple[float, float] | None,
    cutoff_hz: float = 20.0,
    filtered: ArrayLike | None = None,
) -> dict[str, dict[str, float]]:
    """Statistics of the filtered and the raw contact force over an analysis window.

    The raw force is low-pass filtered (``lowpass``, zero phase, ``cutoff_hz``) over the
    *whole* record and only then cut to ``window``, so the filter's edge transients fall
    outside the analysis section as long as the window keeps a margin (a few tenths of a second
    at 20 Hz) from the record's ends; EN 50318 practice takes a section in the middle of the
    line. Returns::

        {"contact_force":     force_statistics(filtered, t, window, loss_force=raw),
         "contact_force_raw": force_statistics(raw,      t, window)}

    ``loss_percent`` is counted on the RAW force in both: contact loss is a physical event of
    the unfiltered force, which the filter would smooth away. ``dt`` must match the step of
    ``t`` (within 1e-6 dt). ``filtered``: ``lowpass(raw_force, dt, cutoff_hz)`` when the caller
    has it already (it is not filtered again). Raises ValueError as ``lowpass`` and
    ``force_statistics`` do.
    """
    raw = _as_1d_finite(raw_force, "contact_statistics: raw_force")
    tt = _as_1d_finite(t, "contact_statistics: t")
    if tt.shape != raw.shape:
        raise ValueError(f"raw_force has shape {raw.shape} but t has shape {tt.shape}")
    dt = _check_dt(dt)
    dt_t = _uniform_dt(tt)
    if abs(dt_t - dt) > _TIME_RTOL * dt:
        raise ValueError(f"dt={dt} s does not match the step of t ({dt_t} s)")
    _window_mask(tt, dt, window)  # fail on a bad window before filtering
    if filtered is None:
        filtered = lowpass(raw, dt, cutoff_hz)
    return {
        "contact_force": force_statistics(filtered, tt, window, loss_force=raw),
        "contact_force_raw": force_statistics(raw, tt, window),
    }


# --------------------------------------------------------------------------------------------
# 3. Fit (normalised mean-square error)
# --------------------------------------------------------------------------------------------
def fit(x: ArrayLike, x_ref: ArrayLike) -> float:
    """Normalised mean-square-error fit of ``x`` against the reference ``x_ref``.

    ::

        fit = 1 - ||x - x_ref||^2 / ||x_ref - mean(x_ref)||^2

    1 is a perfect fit, 0 is no better than the constant ``mean(x_ref)``, and the fit goes to
    -inf as the error grows. This is thesis eq. (4.1) with its denominator corrected: the
    thesis prints ``x - mean(x_ref)`` there (VALIDATION.md section 1). Works for any shape
    (time series, wire profiles); the norms are over all elements.

    Raises ValueError for different shapes, empty or non-finite input, and a constant
    reference (zero denominator).
    """
    a = np.asarray(x, dtype=float)
    r = np.asarray(x_ref, dtype=float)
    if a.shape != r.shape:
        raise ValueError(f"fit: x has shape {a.shape} but x_ref has shape {r.shape}")
    if a.size == 0:
        raise ValueError("fit: x and x_ref are empty")
    if not (np.isfinite(a).all() and np.isfinite(r).all()):
        raise ValueError("fit: x and x_ref must be finite")
    denom = float(np.sum((r - np.mean(r)) ** 2))
    if denom == 0.0:
        raise ValueError(
            "fit: x_ref is constant, ||x_ref - mean(x_ref)||^2 = 0, the fit is undefined"
        )
    return 1.0 - float(np.sum((a - r) ** 2)) / denom


# --------------------------------------------------------------------------------------------
# 4. Power spectral density
# --------------------------------------------------------------------------------------------
def psd(
    signal: ArrayLike, dt: float, fmax: float | None = None, segment_s: float = 10.0,
    pad: int = 1,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """One-sided power spectral density by Welch's method.

    ``scipy.signal.welch`` with a Hann window, segments of ``nperseg = min(N, round(segment_s
    / dt))`` samples, 50 % overlap, constant (mean) detrend per segment, density scaling
    (signal unit^2 / Hz). The bin spacing is ``1 / (nperseg dt)``: the default
    ``segment_s = 10`` s gives 0.1 Hz, fine enough to place the span-passing peak (1.16 Hz at
    250 km/h) next to its neighbours. For the thesis's 10 s records at dt = 7e-4 s this is one
    segment of 14286 samples (a Hann-windowed periodogram, no averaging); longer records are
    averaged over 10 s segments. Shorten ``segment_s`` to trade resolution for less variance.

    ``pad`` > 1 zero-pads each segment to ``pad * nperseg`` samples: the same spectrum sampled
    on a ``pad`` times finer frequency grid, which places a peak between the unpadded bins
    (the resolution, i.e. how close two peaks may be and still be told apart, is unchanged).

    Returns ``(f, Pxx)``, cut to ``f <= fmax`` when ``fmax`` is given. Raises ValueError for
    non-finite samples, a bad ``dt`` or ``segment_s``, fewer than 2 samples, and ``fmax <= 0``.
    """
    from scipy.signal import welch

    x = _as_1d_finite(signal, "psd: signal")
    dt = _check_dt(dt)
    if x.size < 2:
        raise ValueError(f"psd: signal has {x.size} samples, need at least 2")
    if not (math.isfinite(segment_s) and segment_s > 0.0):
        raise ValueError(f"psd: segment_s must be > 0 s, got {segment_s}")
    nperseg = max(2, min(x.size, round(segment_s / dt)))
    if int(pad) < 1:
        raise ValueError(f"psd: pad must be a whole number >= 1, got {pad}")
    def welch_of(part):
        return welch(part, fs=1.0 / dt, window="hann", nperseg=nperseg,
                     nfft=nperseg * int(pad), noverlap=nperseg // 2, detrend="constant",
                     scaling="density")

    # Welch's estimate is the mean of the segments' periodograms: a long record is taken in
    # batches of whole segments (welch holds every segment and its FFT at once, ~4 times the
    # record's size); the weighted mean of the batches is the same estimate
    step = nperseg - nperseg // 2
    n_seg = (x.size - nperseg) // step + 1
    batch = 16
    if n_seg <= batch:
        f, pxx = welch_of(x)
    else:
        pxx = None
        for first in range(0, n_seg, batch):
            count = min(batch, n_seg - first)
            start = first * step
            f, p = welch_of(x[start:start + (count - 1) * step + nperseg])
            pxx = p * count if pxx is None else pxx + p * count
        pxx /= n_seg
    if fmax is not None:
        if not fmax > 0.0:
            raise ValueError(f"psd: fmax must be > 0 Hz, got {fmax}")
        keep = f <= fmax
        f, pxx = f[keep], pxx[keep]
    return f, pxx


def psd_peaks(
    f: ArrayLike, pxx: ArrayLike, fmin: float, fmax: float, n: int
) -> NDArray[np.float64]:
    """Frequencies of the ``n`` highest local maxima of a spectrum in ``fmin <= f <= fmax``.

    Local maxima are found with ``scipy.signal.find_peaks`` on the whole spectrum (so a peak
    right at a band edge is still recognised as one), then kept if inside the band, and the
    ``n`` highest returned, highest first. The frequencies are bin centres: their accuracy is
    the bin spacing of ``f``. Fewer than ``n`` are returned when the band has fewer maxima.
    """
    from scipy.signal import find_peaks

    ff = _as_1d_finite(f, "psd_peaks: f")
    pp = _as_1d_finite(pxx, "psd_peaks: pxx")
    if ff.shape != pp.shape:
        raise ValueError(f"psd_peaks: f has shape {ff.shape} but pxx has shape {pp.shape}")
    if not fmax > fmin:
        raise ValueError(f"psd_peaks: need fmin < fmax, got fmin={fmin}, fmax={fmax}")
    if int(n) != n or n < 1:
        raise ValueError(f"psd_peaks: n must be an integer >= 1, got {n}")
    idx, _ = find_peaks(pp)
    idx = idx[(ff[idx] >= fmin) & (ff[idx] <= fmax)]
    idx = idx[np.argsort(pp[idx], kind="stable")[::-1]][: int(n)]
    return ff[idx]


# --------------------------------------------------------------------------------------------
# 5. EN 50318:2002 acceptance
# --------------------------------------------------------------------------------------------
#: EN 50318:2002 reference-model ranges (inclusive), VALIDATION.md section 2. Force statistics
#: are of the contact force low-pass filtered at 20 Hz over the analysis section; stat_max and
#: stat_min are mean +- 3 std; uplift_mm is the maximum uplift at a support; loss_percent is
#: contact loss (raw force), which must be zero.
EN50318_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "250": {
        "mean": (110.0, 120.0),
        "std": (26.0, 31.0),
        "stat_max": (190.0, 210.0),
        "stat_min": (20.0, 40.0),
        "max": (175.0, 210.0),
        "min": (50.0, 75.0),
        "uplift_mm": (48.0, 55.0),
        "loss_percent": (0.0, 0.0),
    },
    "300": {
        "mean": (110.0, 120.0),
        "std": (32.0, 40.0),
        "stat_max": (210.0, 230.0),
        "stat_min": (-5.0, 20.0),
        "max": (190.0, 225.0),
        "min": (30.0, 55.0),
        "uplift_mm": (55.0, 65.0),
        "loss_percent": (0.0, 0.0),
    },
}

_EN50318_UNITS = {
    "mean": "N",
    "std": "N",
    "stat_max": "N",
    "stat_min": "N",
    "max": "N",
    "min": "N",
    "uplift_mm": "mm",
    "loss_percent": "%",
}


def en50318_assess(
    stats: Mapping[str, float], uplift_mm: float, speed_kmh: float
) -> dict[str, dict[str, object]]:
    """Check results against the EN 50318:2002 reference-model ranges.

    ``stats`` holds ``mean, std, stat_max, stat_min, max, min, loss_percent`` of the contact
    force filtered at 20 Hz over the analysis section, with loss counted on the raw force
    (i.e. ``contact_statistics(...)["contact_force"]``); ``uplift_mm`` is the maximum uplift
    at a support in mm. ``speed_kmh`` selects the 250 or 300 km/h ranges (within 1 km/h).

    Returns ``{quantity: {"value": float, "range": (lo, hi), "pass": bool}}`` for the eight
    quantities of ``EN50318_RANGES`` in its order; a value passes if ``lo <= value <= hi``
    (loss_percent: exactly 0), a NaN fails. Raises ValueError for another speed (listing the
    valid ones) and for a missing quantity in ``stats``.
    """
    key = None
    for k in EN50318_RANGES:
        if abs(float(speed_kmh) - float(k)) <= 1.0:
            key = k
            break
    if key is None:
        valid = ", ".join(f"{k} km/h" for k in EN50318_RANGES)
        raise ValueError(
            f"en50318_assess: no EN 50318:2002 ranges for speed_kmh={speed_kmh}; "
            f"valid speeds (within 1 km/h): {valid}"
        )
    values = dict(stats)
    values["uplift_mm"] = uplift_mm
    missing = [q for q in EN50318_RANGES[key] if q not in values]
    if missing:
        raise ValueError(f"en50318_assess: stats lacks {', '.join(missing)}")
    out: dict[str, dict[str, object]] = {}
    for q, (lo, hi) in EN50318_RANGES[key].items():
        v = float(values[q])
        out[q] = {"value": v, "range": (lo, hi), "pass": bool(lo <= v <= hi)}
    return out


def _format_value(v: float) -> str:
    # two decimals, but never print a small non-zero value (a 0.001 % loss) as 0.00
    return f"{v:.2e}" if 0.0 < abs(v) < 0.005 else f"{v:.2f}"


def format_assessment_table(assessment: Mapping[str, Mapping[str, object]]) -> str:
    """Plain-text table of an ``en50318_assess`` result: quantity, unit, range, value, result.

    The last line counts the passed quantities, e.g. ``overall: FAIL (6/8 pass)``.
    """
    header = ("quantity", "unit", "range", "value", "result")
    rows = []
    for q, a in assessment.items():
        lo, hi = a["range"]  # type: ignore[misc]
        rows.append(
            (
                q,
                _EN50318_UNITS.get(q, ""),
                f"{lo:g} .. {hi:g}",
                _format_value(float(a["value"])),  # type: ignore[arg-type]
                "PASS" if a["pass"] else "FAIL",
            )
        )
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]

    def line(r: Sequence[str]) -> str:
        left = [r[0].ljust(widths[0]), r[1].ljust(widths[1])]
        right = [r[i].rjust(widths[i]) for i in range(2, 4)] + [r[4].ljust(widths[4])]
        return "  ".join(left + right).rstrip()

    n_pass = sum(1 for a in assessment.values() if a["pass"])
    overall = "PASS" if n_pass == len(rows) else "FAIL"
    lines = [line(header), "  ".join("-" * w for w in widths)]
    lines += [line(r) for r in rows]
    lines.append(f"overall: {overall} ({n_pass}/{len(rows)} pass)")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# 6. Plots
# --------------------------------------------------------------------------------------------
def _new_axes(figsize: tuple[float, float] = (8.0, 4.5)):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def _save(fig, ax, path: PathLike, legend: str = "best") -> Path:
    ax.grid(True, alpha=0.4)
    if ax.get_legend_handles_labels()[0]:
        # "best" tests every vertex of every curve against the legend box: for long time
        # series a fixed corner (``legend``) saves ~0.1 s a figure
        ax.legend(loc=legend, fontsize="small")
    # fixed margins for the fixed figure sizes of _new_axes: tight_layout draws the whole
    # figure once more to measure it (~45 % of a figure's time)
    width = fig.get_figwidth()
    fig.subplots_adjust(left=0.9 / width, right=1.0 - 0.25 / width, bottom=0.13, top=0.92)
    out = Path(path)
    # fast zlib level: the default (6) costs ~0.25 s per figure here for ~10% smaller files
    fig.savefig(out, dpi=120, format="png", pil_kwargs={"compress_level": 1})
    return out


def plot_contact_force(
    path: PathLike,
    t: ArrayLike,
    raw: ArrayLike,
    filtered: ArrayLike,
    window: tuple[float, float] | None = None,
    label: str = "",
    title: str = "Contact force",
    raw_band: tuple | None = None,
    filtered_band: tuple | None = None,
) -> Path:
    """Raw (thin) and filtered (thick) contact force over time; the analysis window shaded.

    ``label`` prefixes the legend entries (e.g. ``"LS"``). ``raw_band = (t_mid, lo, hi,
    width)``: draw the raw force as its range (min to max) in bins of ``width`` seconds
    instead of the ``raw`` curve (long records: every peak and every contact loss stays
    visible, and drawing costs the same for any length); ``filtered_band`` alike for the
    filtered force. Returns the PNG path.
    """
    fig, ax = _new_axes()
    prefix = f"{label} " if label else ""
    if raw_band is None:
        ax.plot(t, raw, lw=0.6, alpha=0.6, color="tab:gray", label=f"{prefix}raw")
    else:
        tb, lo, hi, width = raw_band
        ax.fill_between(tb, lo, hi, step="mid", lw=0.0, alpha=0.5, color="tab:gray",
                        label=f"{prefix}raw, range per {width:.3g} s")
    if filtered_band is None:
        ax.plot(t, filtered, lw=1.8, color="tab:blue", label=f"{prefix}filtered")
    else:
        tb, lo, hi, width = filtered_band
        ax.fill_between(tb, lo, hi, step="mid", lw=0.0, alpha=0.6, color="tab:blue",
                        label=f"{prefix}filtered, range per {width:.3g} s")
    ax.axhline(0.0, color="k", lw=0.8)
    if window is not None:
        ax.axvspan(window[0], window[1], color="tab:orange", alpha=0.12, label="analysis window")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("contact force F [N]")
    ax.set_title(title)
    return _save(fig, ax, path, legend="upper right")


def plot_overlay(
    path: PathLike,
    series: Sequence[tuple[str, ArrayLike, ArrayLike]],
    ylabel: str,
    title: str,
    xlabel: str = "time t [s]",
    bands: Sequence[tuple[str, ArrayLike, ArrayLike, ArrayLike]] = (),
) -> Path:
    """Overlay of several curves ``series = [(label, x, y), ...]`` (e.g. LS vs SS head
    displacement) and ranges ``bands = [(label, x_mid, lo, hi), ...]`` (a long record as its
    min to max per bin). ``ylabel``/``xlabel`` should carry units. Returns the PNG path."""
    fig, ax = _new_axes()
    for label, x, y in series:
        ax.plot(x, y, lw=1.2, label=label)
    for label, x, lo, hi in bands:
        ax.fill_between(x, lo, hi, step="mid", lw=0.0, alpha=0.6, label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return _save(fig, ax, path)


def plot_psd(
    path: PathLike,
    curves: Sequence[tuple[str, ArrayLike, ArrayLike]],
    fmax: float = 30.0,
    ylabel: str = "PSD [N²/Hz]",
    title: str = "Power spectral density",
    marks: Sequence[tuple[str, float]] = (),
) -> Path:
    """Spectra ``curves = [(label, f, Pxx), ...]`` on a log scale for ``0 < f <= fmax``.

    ``marks = [(label, frequency), ...]`` draws dashed vertical lines, e.g. the expected
    span-passing (1.16 Hz) and dropper (10.4 Hz) frequencies. Returns the PNG path.
    """
    fig, ax = _new_axes()
    for label, f, p in curves:
        ff = np.asarray(f, dtype=float)
        pp = np.asarray(p, dtype=float)
        keep = (ff > 0.0) & (ff <= fmax) & (pp > 0.0)  # log scale: no DC bin, no zeros
        ax.semilogy(ff[keep], pp[keep], lw=1.2, label=label)
    for label, fm in marks:
        ax.axvline(fm, ls="--", lw=0.9, color="k", alpha=0.6)
        ax.annotate(
            label,
            (fm, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(3, -12),
            textcoords="offset points",
            fontsize="small",
        )
    from matplotlib.ticker import LogFormatter, NullFormatter

    # plain "1e-05" tick labels: the default 10^x labels go through mathtext (~0.1 s a figure)
    ax.yaxis.set_major_formatter(LogFormatter())
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlim(0.0, fmax)
    ax.set_xlabel("frequency f [Hz]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return _save(fig, ax, path)


def plot_wires(
    path: PathLike,
    snapshots: Sequence[tuple[str, ArrayLike, ArrayLike, ArrayLike]],
    title: str = "Catenary",
    ylabel: str = "vertical position w [m]",
) -> Path:
    """Carrier wire (solid) and contact wire (dashed) in one axes, in metres.

    ``snapshots = [(label, x, w_carrier, w_contact), ...]``: one colour per snapshot (e.g. one
    time, or LS vs SS at the same time); x and w in metres. Returns the PNG path.
    """
    fig, ax = _new_axes((9.0, 4.5))
    for i, (label, x, w_carrier, w_contact) in enumerate(snapshots):
        color = f"C{i % 10}"
        ax.plot(x, w_carrier, color=color, lw=1.2, label=f"{label} carrier wire")
        ax.plot(x, w_contact, color=color, lw=1.2, ls="--", label=f"{label} contact wire")
    ax.set_xlabel("position x [m]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return _save(fig, ax, path)


def plot_fit_over_time(
    path: PathLike,
    t: ArrayLike,
    fits: Mapping[str, ArrayLike] | Sequence[tuple[str, ArrayLike]],
    title: str = "Fit over time",
) -> Path:
    """Fit values over time (e.g. the contact-wire fit of SS vs LS at each step, thesis
    Fig. 4.8); ``fits`` maps a label to an array aligned with ``t`` (a dict or a list of
    pairs). The view is clipped below at -1 so that bad stretches do not hide the rest.
    Returns the PNG path."""
    items = list(fits.items()) if isinstance(fits, Mapping) else list(fits)
    fig, ax = _new_axes()
    lowest = 0.0
    for label, values in items:
        v = np.asarray(values, dtype=float)
        ax.plot(t, v, lw=1.2, label=label)
        if np.isfinite(v).any():
            lowest = min(lowest, float(np.nanmin(v[np.isfinite(v)])))
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_ylim(max(lowest, -1.0) - 0.05, 1.05)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("fit [-]")
    ax.set_title(title)
    return _save(fig, ax, path)


# --------------------------------------------------------------------------------------------
# 7. CSV files
# --------------------------------------------------------------------------------------------
_FLOAT_FMT = "%.17g"  # 17 significant digits: every double reads back bit for bit


def _check_names(names: Sequence[str]) -> list[str]:
    names = [str(n) for n in names]
    if not names:
        raise ValueError("need at least one column name")
    for n in names:
        if not n or n != n.strip() or any(c in n for c in ",\n\r\"'"):
            raise ValueError(
                f"column name {n!r} is not allowed: names must be non-empty, without "
                "surrounding spaces, commas, quotes or line breaks"
            )
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"duplicate column names: {', '.join(dup)}")
    return names


def write_timeseries_csv(path: PathLike, columns: Mapping[str, ArrayLike]) -> Path:
    """Write equal-length 1-D columns to a CSV file with full precision.

    Format: first line the column names separated by commas (no ``#``), then one line per
    sample, values as ``%.17g`` (17 significant digits, so each float64 reads back exactly;
    ``nan``/``inf`` are written as such). All values are stored as float64 (integers exactly up
    to 2**53). Returns the path.
    """
    names = _check_names(list(columns))
    arrays = [np.asarray(columns[n], dtype=float) for n in names]
    for n, a in zip(names, arrays, strict=True):
        if a.ndim != 1:
            raise ValueError(f"column {n!r} must be 1-D, got shape {a.shape}")
    lengths = {n: a.size for n, a in zip(names, arrays, strict=True)}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"columns differ in length: {lengths}")
    out = Path(path)
    data = np.column_stack(arrays) if arrays[0].size else np.empty((0, len(names)))
    np.savetxt(out, data, fmt=_FLOAT_FMT, delimiter=",", header=",".join(names), comments="")
    return out


def read_timeseries_csv(path: PathLike) -> dict[str, NDArray[np.float64]]:
    """Read a CSV written by ``write_timeseries_csv`` or ``TimeseriesWriter``.

    Returns ``{name: float64 array}`` in the file's column order. A file with a header and no
    rows gives empty arrays. Raises ValueError for a missing header or a row of the wrong
    length.
    """
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().rstrip("\r\n")
        lines = [ln for ln in fh if ln.strip()]
    if not header:
        raise ValueError(f"{path}: no header line of column names")
    names = header.split(",")
    if not lines:
        return {n: np.empty(0) for n in names}
    data = np.loadtxt(lines, delimiter=",", dtype=float, ndmin=2)
    if data.shape[1] != len(names):
        raise ValueError(f"{path}: {len(names)} column names but {data.shape[1]} values per row")
    return {n: data[:, i].copy() for i, n in enumerate(names)}


class TimeseriesWriter:
    """Streaming CSV writer in the format of ``write_timeseries_csv``, one row per step.

    Each row is handed to the operating system at once (``flush_every=1``, or every
    ``flush_every`` rows), so a run that fails or is killed keeps the rows it computed so far
    on disk. Usable as a context manager; leaving the block, also by an exception, closes the
    file.

    >>> with TimeseriesWriter("out.csv", ["t", "F"]) as w:   # doctest: +SKIP
    ...     w.write_row([0.0, 120.0])
    """

    def __init__(self, path: PathLike, names: Sequence[str], flush_every: int = 1) -> None:
        self.names = _check_names(names)
        if int(flush_every) != flush_every or flush_every < 1:
            raise ValueError(f"flush_every must be an integer >= 1, got {flush_every}")
        self.path = Path(path)
        self.flush_every = int(flush_every)
        self.rows_written = 0
        self._fh: IO[str] | None = open(self.path, "w", encoding="utf-8", newline="\n")
        self._fh.write(",".join(self.names) + "\n")
        self._row_fmt = ",".join([_FLOAT_FMT] * len(self.names)) + "\n"
        self._fh.flush()

    def write_row(self, values: Sequence[float] | ArrayLike) -> None:
        """Append one row (one value per column name, converted to float)."""
        if self._fh is None:
            raise ValueError(f"TimeseriesWriter for {self.path} is closed")
        # one formatting call per row: the rows of a co-simulation are written every step
        row = tuple(values) if isinstance(values, list | tuple) else tuple(
            np.asarray(values, dtype=float).ravel())
        if len(row) != len(self.names):
            raise ValueError(
                f"row has {len(row)} values but the file has {len(self.names)} columns "
                f"({', '.join(self.names)})"
            )
        try:
            self._fh.write(self._row_fmt % row)
        except TypeError:  # a value that is not a number
            self._fh.write(self._row_fmt % tuple(float(v) for v in row))
        self.rows_written += 1
        if self.rows_written % self.flush_every == 0:
            self._fh.flush()

    def flush(self) -> None:
        """Hand buffered rows to the operating system."""
        if self._fh is not None:
            self._fh.flush()

    def close(self) -> None:
        """Flush and close the file; closing twice is harmless."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    @property
    def closed(self) -> bool:
        return self._fh is None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()
