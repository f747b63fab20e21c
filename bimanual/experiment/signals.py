"""Signal processing of recorded trials (paper section 2): low-pass filter and differentiation.

- Butterworth low-pass, 3rd order, cutoff 7.5 Hz by default. ``zero_phase=True`` runs it forward
  and backward (``scipy.signal.filtfilt``): the phase lag vanishes, the effective order doubles
  and the response at the design cutoff is -6 dB instead of -3 dB. The cutoff given is the
  **design cutoff of the single pass**, as the paper states it. ``zero_phase=False`` runs the
  causal filter once (``lfilter``), with its phase lag.
- Five-point central difference ``f'(t) = (f(t-2h) - 8 f(t-h) + 8 f(t+h) - f(t+2h)) / (12 h)``,
  error ``O(h^4)``. At the two first and the two last samples, where the central stencil does not
  fit, one-sided five-point stencils of the same order are used.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, filtfilt, lfilter

from ..errors import InputError

FILTER_ORDER = 3
CUTOFF_HZ = 7.5


def minimum_samples(order: int = FILTER_ORDER) -> int:
    """Fewest samples that ``filtfilt`` accepts for a Butterworth filter of ``order``."""
    return 3 * (order + 1) + 1


def low_pass(
    signal: np.ndarray,
    rate_hz: float,
    cutoff_hz: float = CUTOFF_HZ,
    order: int = FILTER_ORDER,
    zero_phase: bool = True,
) -> np.ndarray:
    """Butterworth low-pass along axis 0 (samples); ``cutoff_hz`` must lie in (0, rate_hz / 2)."""
    if not 0 < cutoff_hz < rate_hz / 2:
        raise InputError(
            f"low-pass cutoff {cutoff_hz:g} Hz must lie between 0 and the Nyquist frequency "
            f"{rate_hz / 2:g} Hz of a recording sampled at {rate_hz:g} Hz"
        )
    b, a = butter(order, cutoff_hz / (rate_hz / 2))
    if zero_phase:
        return filtfilt(b, a, signal, axis=0)
    return lfilter(b, a, signal, axis=0)


_FORWARD = np.array([-25.0, 48.0, -36.0, 16.0, -3.0]) / 12.0  # f'(x0) from f(x0..x4)
_SECOND = np.array([-3.0, -10.0, 18.0, -6.0, 1.0]) / 12.0  # f'(x1) from f(x0..x4)


def five_point_derivative(signal: np.ndarray, dt: float) -> np.ndarray:
    """Time derivative along axis 0 by the five-point stencil (fourth order everywhere)."""
    f = np.asarray(signal, dtype=float)
    if f.shape[0] < 5:
        raise ValueError("five-point differentiation needs at least 5 samples")
    out = np.empty_like(f)
    out[2:-2] = (f[:-4] - 8 * f[1:-3] + 8 * f[3:-1] - f[4:]) / (12 * dt)
    head, tail = f[:5], f[-5:]
    out[0] = np.tensordot(_FORWARD, head, axes=1) / dt
    out[1] = np.tensordot(_SECOND, head, axes=1) / dt
    out[-1] = -np.tensordot(_FORWARD, tail[::-1], axes=1) / dt
    out[-2] = -np.tensordot(_SECOND, tail[::-1], axes=1) / dt
    return out
