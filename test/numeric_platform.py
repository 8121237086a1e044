"""Which recorded numbers a bit-for-bit test compares with, on this machine.

The simulator and the optimisers give the same bits for the same seed on one machine, but not on
every machine: numpy dispatches its ufuncs (exp, sin, power, ...) to AVX-512 or AVX2 kernels by
the CPU, and OpenBLAS its BLAS and LAPACK kernels, each rounding in its own way.  The records
under test/data were made on AVX-512 machines (numpy's X86_V4 kernels); the ones for AVX2
machines (X86_V3) sit beside them as ``<name>.X86_V3.json``.  On a machine of another kind the
bit-for-bit tests are skipped with the command that records its numbers.
"""
import json
import pathlib

import numpy as np
import pytest

DATA = pathlib.Path(__file__).resolve().parent / 'data'
#: The platform the original records were made on.
ORIGINAL = 'X86_V4'
#: The platform the sample bags under bags/ were recorded on (update when re-recording them).
SAMPLE_BAGS = 'X86_V3'
#: The platform the closed-loop sample bag (bags/sample_closed_loop) was recorded on.
SAMPLE_CLOSED_LOOP = 'X86_V3'


def numeric_platform():
    """Return 'X86_V4' (numpy's AVX-512 kernels), 'X86_V3' (AVX2) or the machine's features."""
    features = np._core._multiarray_umath.__cpu_features__
    if features.get('AVX512_SKX'):
        return 'X86_V4'
    if features.get('AVX2') and features.get('FMA3'):
        return 'X86_V3'
    return '+'.join(sorted(name for name, present in features.items() if present)) or 'unknown'


def record_path(name, platform=None):
    """Return the path of record ``name`` (e.g. 'flight_reference') for ``platform``."""
    platform = numeric_platform() if platform is None else platform
    return DATA / (f'{name}.json' if platform == ORIGINAL else f'{name}.{platform}.json')


def load_record(name, how_to_record):
    """Return record ``name`` of this machine's platform, or skip saying how to record it."""
    path = record_path(name)
    if not path.exists():
        pytest.skip(f'no {name} record for numeric platform {numeric_platform()}: '
                    f'{how_to_record}')
    return json.loads(path.read_text())
