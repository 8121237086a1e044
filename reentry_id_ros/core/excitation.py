"""The 3-2-1-1 identification input of eq. (9), repeated once per identification window.

Deflections are in deg, in the order of :data:`reentry_id_ros.core.telemetry.INPUT_NAMES`
(elevator, aileron, rudder), superimposed on zero: the caller adds trim and
stability-augmentation commands.
"""
from dataclasses import dataclass

import numpy as np

from .telemetry import INPUT_NAMES, N_INPUTS

#: Eq. (9): |a| <= 10 deg.
MAX_AMPLITUDE_DEG = 10.0
#: Pulse lengths of the 3-2-1-1 in units of the pulse width T.
PULSE_LENGTHS = (3, 2, 1, 1)
#: Total length of one 3-2-1-1 in units of T.
SEQUENCE_LENGTH = sum(PULSE_LENGTHS)
#: Where the aileron and rudder start inside the free time (period - 7 T), as fractions.
DEFAULT_STAGGER = (0.0, 0.4, 0.8)
_SWITCH_TOLERANCE = 1e-9


def three_two_one_one(t, amplitude, pulse_width):
    """Return the 3-2-1-1 deflection of eq. (9) at time(s) ``t`` (same unit as ``amplitude``).

    +a on [0, 3T), -a on [3T, 5T), +a on [5T, 6T), -a on [6T, 7T) and 0 before 0 and from 7T on:
    the switching times t1..t4 of eq. (9) are 3T, 5T, 6T, 7T (the paper lists them without
    values; 3, 2, 1, 1 pulse widths is the 3-2-1-1 standard).  Vectorised over ``t``; T in s.
    """
    # In units of T; a time within 1e-9 T before a switching instant counts as after it, so that
    # grid samples k dt that should fall on a switch do so despite rounding.
    s = np.asarray(t, dtype=float) / float(pulse_width) + _SWITCH_TOLERANCE
    a = float(amplitude)
    out = np.where(s < 3.0, a, -a)
    out = np.where(s >= 5.0, a, out)
    out = np.where(s >= 6.0, -a, out)
    out = np.where((s < 0.0) | (s >= 7.0), 0.0, out)
    return out[()]


@dataclass
class ExcitationSchedule:
    """Repeated 3-2-1-1 inputs (eq. (9)) on the three surfaces, one sequence per ``period``.

    ``amplitudes`` (elevator, aileron, rudder), deg, each within +/-10 deg (eq. (9));
    ``pulse_width`` T, s; ``period`` s (one identification window, 1.5 s = 50 steps of 0.03 s);
    ``offsets`` start of each surface's sequence inside the period, s (None: staggered by
    :data:`DEFAULT_STAGGER` of the free time period - 7 T, so that the surfaces do not switch at
    the same instants and all three sequences end inside the period).  ``enabled`` False gives
    zero deflections.  Nothing is applied before t = 0.
    """

    amplitudes: tuple = (1.0, 1.0, 1.0)
    pulse_width: float = 0.15
    period: float = 1.5
    offsets: tuple = None
    enabled: bool = True

    def __post_init__(self):
        self.amplitudes = tuple(float(a) for a in self.amplitudes)
        if len(self.amplitudes) != N_INPUTS:
            raise ValueError(f'need {N_INPUTS} amplitudes {INPUT_NAMES}, got {self.amplitudes}')
        for name, a in zip(INPUT_NAMES, self.amplitudes):
            if not abs(a) <= MAX_AMPLITUDE_DEG:
                raise ValueError(f'{name} amplitude {a} deg is outside the eq. (9) range '
                                 f'[-{MAX_AMPLITUDE_DEG}, {MAX_AMPLITUDE_DEG}] deg')
        self.pulse_width = float(self.pulse_width)
        self.period = float(self.period)
        if not self.pulse_width > 0.0:
            raise ValueError(f'pulse width must be > 0 s, got {self.pulse_width}')
        length = SEQUENCE_LENGTH * self.pulse_width
        slack = self.period - length
        tolerance = 1e-9 * self.period
        if slack < -tolerance:
            raise ValueError(f'a 3-2-1-1 of 7 x {self.pulse_width} s = {length:g} s does not fit '
                             f'in the period of {self.period} s')
        if self.offsets is None:
            self.offsets = tuple(f * max(slack, 0.0) for f in DEFAULT_STAGGER)
        self.offsets = tuple(float(o) for o in self.offsets)
        if len(self.offsets) != N_INPUTS:
            raise ValueError(f'need {N_INPUTS} offsets {INPUT_NAMES}, got {self.offsets}')
        for name, offset in zip(INPUT_NAMES, self.offsets):
            if offset < -tolerance or offset + length > self.period + tolerance:
                raise ValueError(f'{name} offset {offset} s: its 3-2-1-1 ({length:g} s) must lie '
                                 f'inside the period [0, {self.period}] s')

    @property
    def sequence_length(self):
        """Return the length 7 T of one 3-2-1-1, s."""
        return SEQUENCE_LENGTH * self.pulse_width

    def deflections(self, times):
        """Return the elevator, aileron and rudder deflections, deg, (n, 3) at ``times`` (s)."""
        times = np.atleast_1d(np.asarray(times, dtype=float))
        out = np.zeros((len(times), N_INPUTS))
        if not self.enabled:
            return out
        # Time since the start of the current period (same rounding guard as the switches).
        phase = times - self.period * np.floor(times / self.period + _SWITCH_TOLERANCE)
        for i, (a, offset) in enumerate(zip(self.amplitudes, self.offsets)):
            out[:, i] = three_two_one_one(phase - offset, a, self.pulse_width)
        out[times < -_SWITCH_TOLERANCE * self.pulse_width] = 0.0
        return out

    def deflection(self, t):
        """Return the (3,) deflections (elevator, aileron, rudder), deg, at time ``t`` (s)."""
        return self.deflections([t])[0]
