"""FSR transduction: button force -> FlexiForce A301 conductance -> 150 kOhm divider -> ADC.

The A301's conductance is linear in force (Tekscan: "the conductance curve is linear"),
``G = g * F`` with a part-to-part gain ``g`` and a soft saturation at ``G_MAX``. Each FSR
sits on the high side of a divider to the 5 V rail with the 150 kOhm resistor to ground:

    V = 5 V * R_fixed / (R_fixed + R_fsr) = 5 V * x / (1 + x),  x = R_fixed * G

so that the Arduino's 10-bit counts rise with force (0 with the button unloaded, > 5 MOhm).
The sensor's own imperfections follow the datasheet: hysteresis < 4.5 % of full scale (a
rate-independent Prandtl-Ishlinskii operator whose loop grows in proportion to the
excursion: a share ``HYSTERESIS_SHARE`` of the force passes through play operators with
log-spaced thresholds up to half the full scale, so a small reversal keeps > 84 % of its
amplitude and the loop over the full range is ``HYSTERESIS_FS`` of full scale), drift
< 5 % per logarithmic time decade under constant load (a sum of first-order lags at 1,
10, 100, 1000 s), +0.36 %/C sensitivity to temperature; plus conductance noise, electrical
noise, ADC quantisation and multiplexer carry-over (the ADC's sample-and-hold sees the
previous channel through the high source impedance). Parameters: docs/fmg-model.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from twin.frames import ADC_MAX_COUNT

SUPPLY_V = 5.0
R_FIXED_OHM = 150e3
FULL_SCALE_N = 4.448  # A301 standard range, 1 lb
#: Nominal conductance per newton: R_fsr = 50 kOhm at 1 lb (typical order for the 1 lb
#: range; places half ADC scale at 1.5 N with the 150 kOhm divider).
G_PER_N = 1.0 / (50e3 * FULL_SCALE_N)
G_MAX_S = 1.0 / 2e3  # film saturation: R_fsr no lower than ~2 kOhm
PART_GAIN_LOG_SD = 0.15  # part-to-part sensitivity spread (~ +-15 %)
HYSTERESIS_FS = 0.03  # loop width over the full 0-FS-0 cycle, fraction of FS (< 4.5 %)
#: Play thresholds of the Prandtl-Ishlinskii operator, log-spaced (octaves) from FS/256 to
#: FS/2: a scale-free density, so the loop of an excursion A is ~ proportional to A.
HYSTERESIS_N_PLAYS = 8
#: Share of the force through the plays; with these thresholds the mean play loop is 0.187 A,
#: so 0.16 gives a full-range loop of 3.0 % FS.
HYSTERESIS_SHARE = 0.16
CREEP_PER_DECADE = 0.03  # under constant load (< 5 % per log time decade)
CREEP_TAUS_S = (1.0, 10.0, 100.0, 1000.0)
TEMP_COEFF_PER_C = 0.0036  # sensitivity change per degree C
G_NOISE_REL = 0.01  # conductance noise, relative
V_NOISE_COUNTS = 0.7  # electrical noise at the ADC input, counts rms
MUX_CARRYOVER = 0.02  # fraction of the previous channel's voltage held by the ADC


def conductance_s(force_n: np.ndarray, gain: np.ndarray | float = 1.0) -> np.ndarray:
    """FSR conductance (S) for a force (N): linear, soft-saturating at G_MAX_S."""
    g_lin = G_PER_N * np.asarray(gain) * np.maximum(np.asarray(force_n, dtype=float), 0.0)
    return g_lin / (1.0 + g_lin / G_MAX_S)


def divider_v(conductance: np.ndarray) -> np.ndarray:
    """Divider output (V): FSR to the 5 V rail, 150 kOhm to ground."""
    x = R_FIXED_OHM * np.asarray(conductance)
    return SUPPLY_V * x / (1.0 + x)


def adc_counts(volts: np.ndarray) -> np.ndarray:
    """10-bit ADC with a 5 V reference: floor(1024 V / 5 V), clipped to 0..1023."""
    return np.clip(
        np.floor(np.asarray(volts) * (ADC_MAX_COUNT + 1) / SUPPLY_V), 0, ADC_MAX_COUNT
    ).astype(np.uint16)


def static_counts(force_n: np.ndarray, gain: np.ndarray | float = 1.0) -> np.ndarray:
    """Noise-free steady-state counts for a force (no hysteresis, creep, noise)."""
    return adc_counts(divider_v(conductance_s(force_n, gain)))


def play_operator(x: np.ndarray, half_width: float | np.ndarray) -> np.ndarray:
    """Backlash (play) operator along axis 0: output lags by up to ``half_width``.

    Loading reads ``x - r``, unloading ``x + r``: a band of 2 r. ``half_width`` broadcasts
    against a frame ``x[t]`` (one threshold per trailing column).
    """
    y = np.empty_like(x)
    y[0] = x[0]
    lo, hi = x - half_width, x + half_width
    prev = y[0]
    for t in range(1, len(x)):
        prev = np.minimum(np.maximum(prev, lo[t]), hi[t])
        y[t] = prev
    return y


def hysteresis(force_n: np.ndarray, full_scale_n: float = 0.0) -> np.ndarray:
    """Rate-independent hysteresis along axis 0 whose loop scales with the excursion.

    ``F' = (1 - s) F + s mean_k play(F, r_k)`` with ``r_k = FS / 2^(K - k)``, ``k = 1..K``
    (a Prandtl-Ishlinskii operator with a log-uniform threshold density). An excursion A opens
    a loop of about ``0.18 s A`` at mid-range (``HYSTERESIS_FS`` x FS over the full range); a
    reversal of any size keeps at least ``1 - s`` of its amplitude.

    Args:
        force_n: forces (T, ...) in N.
        full_scale_n: the film's full scale (``FULL_SCALE_N`` when 0).
    """
    fs = full_scale_n or FULL_SCALE_N
    thresholds = 0.5 * fs * 2.0 ** -np.arange(HYSTERESIS_N_PLAYS - 1, -1, -1)
    x = np.asarray(force_n, dtype=float)
    plays = play_operator(np.repeat(x[..., None], HYSTERESIS_N_PLAYS, axis=-1), thresholds).mean(
        axis=-1
    )
    return (1.0 - HYSTERESIS_SHARE) * x + HYSTERESIS_SHARE * plays


def creep(force_n: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Force as the film reports it after creep: + CREEP_PER_DECADE per decade under load."""
    dt = float(np.median(np.diff(t_s))) if len(t_s) > 1 else 0.01
    extra = np.zeros_like(force_n)
    for tau in CREEP_TAUS_S:
        alpha = 1.0 - np.exp(-dt / tau)
        extra += lfilter([alpha], [1.0, alpha - 1.0], force_n, axis=0)
    return force_n + CREEP_PER_DECADE * extra


@dataclass
class FsrArray:
    """The device's 32 physical sensors and their read-out electronics.

    Attributes:
        part_gain: sensitivity of each sensor relative to nominal (part-to-part), (32,).
        device_seed: the seed the gains were drawn from.
    """

    part_gain: np.ndarray
    device_seed: int

    @classmethod
    def from_seed(cls, device_seed: int, n: int = 32) -> FsrArray:
        """One physical device: part-to-part gains drawn from ``device_seed``."""
        rng = np.random.default_rng(int(device_seed))
        return cls(
            part_gain=np.exp(rng.normal(0.0, PART_GAIN_LOG_SD, n)), device_seed=int(device_seed)
        )

    def counts(
        self,
        force_n: np.ndarray,
        t_s: np.ndarray,
        temperature_rise_c: np.ndarray,
        rng: np.random.Generator | None,
    ) -> np.ndarray:
        """ADC counts (T, 32) uint16 for button forces (T, 32) over a session.

        Args:
            force_n: button forces (N).
            t_s: session times (s), from donning.
            temperature_rise_c: sensor temperature above room (C), (T,).
            rng: noise source; None gives the noise-free read-out.
        """
        f = creep(hysteresis(force_n), t_s)
        gain = (
            self.part_gain[None, :]
            * (1.0 + TEMP_COEFF_PER_C * np.asarray(temperature_rise_c))[:, None]
        )
        g = conductance_s(f, gain)
        if rng is not None:
            g = g * (1.0 + G_NOISE_REL * rng.standard_normal(g.shape))
        v = divider_v(g)
        # Channels are read in order 1..32; each sample keeps a little of the previous one.
        prev = np.concatenate([np.roll(v[:, -1:], 1, axis=0), v[:, :-1]], axis=1)
        prev[0, 0] = v[0, 0]
        v = (1.0 - MUX_CARRYOVER) * v + MUX_CARRYOVER * prev
        if rng is not None:
            v = v + V_NOISE_COUNTS * SUPPLY_V / (ADC_MAX_COUNT + 1) * rng.standard_normal(v.shape)
        return adc_counts(v)
