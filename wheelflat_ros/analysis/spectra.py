# Copyright 2026 The wheelflat_ros Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Amplitude spectra: the one DFT used by the summary and by the plots.

The spectrum of a signal x_0 .. x_{N-1} sampled every dt is the single-sided
amplitude of the DFT of the mean-removed signal, without a window:
``A_0 = |X_0| / N`` and ``A_k = 2 |X_k| / N`` for 0 < k < N/2 (the Nyquist
bin, when N is even, is not doubled), at ``f_k = k / (N dt)``.  A sine of
amplitude a at a bin frequency has the amplitude a.
"""

from typing import Optional, Tuple

import numpy as np

#: Peaks are searched from this frequency up: below it are the wheel
#: revolution (8.9 Hz at 100 km/h) and its first harmonics, and the slow
#: sway of the vehicle on its suspension.
PEAK_MIN_HZ = 20.0


def amplitude_spectrum(signal, dt_s: float) -> Tuple[np.ndarray, np.ndarray]:
    """Return ``(frequency_hz, amplitude)`` of ``signal`` sampled every ``dt_s``.

    The amplitude is in the unit of the signal.
    """
    x = np.asarray(signal, dtype=float)
    n = x.shape[0]
    if n == 0:
        return np.zeros(0), np.zeros(0)
    amp = np.abs(np.fft.rfft(x - x.mean())) / n
    amp[1:(n + 1) // 2] *= 2.0
    return np.fft.rfftfreq(n, dt_s), amp


def spectrum_peak(signal, dt_s: float, min_hz: float = PEAK_MIN_HZ
                  ) -> Tuple[Optional[float], Optional[float]]:
    """Frequency and amplitude of the largest spectral line from min_hz up to Nyquist.

    Returns ``(None, None)`` when no line lies in the band (a signal of one
    sample has none).
    """
    freq, amp = amplitude_spectrum(signal, dt_s)
    band = freq >= min_hz
    if not band.any():
        return None, None
    k = int(np.flatnonzero(band)[np.argmax(amp[band])])
    return float(freq[k]), float(amp[k])
