"""The Monte Carlo random stream of one sample: NumPy's ``default_rng([seed, sample])`` doubles, in pure Python.

A sample's draws come from ``np.random.default_rng([seed, s])`` (theory.md
§8: sample ``s`` is the same whatever the number of samples).  Building that
generator (a ``SeedSequence``, its ``generate_state``, a ``PCG64``) and one
``Generator.uniform`` call cost far more than the draws themselves, most of
the time a sample takes to generate.  :class:`Streams` computes the same
bits: NumPy's ``SeedSequence`` hash of the entropy words ``[seed, s]``
(pool of four 32-bit words) for a block of samples at once in uint32
arithmetic (:func:`seed_states`), the ``PCG64`` (XSL-RR 128/64) seeding
from four 64-bit words of its state, and, per draw in Python integers,
``next_double = (next_uint64 >> 11) * 2**-53`` (:class:`SampleStream`).
``Generator.uniform(low, high)`` is ``low + (high - low) * next_double`` per
element in order, so :func:`uniform` gives its floats with the same IEEE
operations.  The streams equal NumPy's for every seed and sample the tests
try (tests/test_sweep_draws.py); a sweep with a normal draw takes NumPy's
generator itself.
"""
from __future__ import annotations

import math

import numpy as np

# numpy/random/bit_generator.pyx (SeedSequence)
_POOL = 4
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_M32 = 0xFFFFFFFF
# numpy/random/src/pcg64 (PCG_DEFAULT_MULTIPLIER_128)
_PCG_MULT = (2549297995355413924 << 64) + 4865540595714422341
_M64 = (1 << 64) - 1
_M128 = (1 << 128) - 1
_DOUBLE = 1.0 / 9007199254740992.0  # 2**-53


def _words(n: int) -> list[int]:
    """The 32-bit words of a whole number >= 0, least significant first (``[0]`` for 0), as NumPy's
    ``_int_to_uint32_array``."""
    if n == 0:
        return [0]
    out = []
    while n > 0:
        out.append(n & _M32)
        n >>= 32
    return out


def _pools(entropy: np.ndarray) -> np.ndarray:
    """``SeedSequence(entropy_row).pool`` of each row of ``entropy``: its words hashed into four and mixed.

    Parameters
    ----------
    entropy : ndarray of uint32, shape (m, k)
        One sequence's entropy words per row (NumPy's ``get_assembled_entropy``; no spawn key).

    Returns
    -------
    ndarray of uint32, shape (m, 4)

    Notes
    -----
    The hash constant's sequence does not depend on the words, so the rows are hashed together, in
    NumPy's order (uint32 arithmetic wraps as the C code's does).
    """
    h = [np.uint32(_INIT_A)]

    def hashmix(value):
        value = value ^ h[0]
        h[0] = np.uint32((int(h[0]) * _MULT_A) & _M32)
        value = value * h[0]
        return value ^ (value >> np.uint32(16))

    def mix(x, y):
        r = np.uint32(_MIX_L) * x - np.uint32(_MIX_R) * y
        return r ^ (r >> np.uint32(16))

    m, k = entropy.shape
    zero = np.zeros(m, np.uint32)
    pool = [hashmix(entropy[:, i] if i < k else zero) for i in range(_POOL)]
    for src in range(_POOL):
        for dst in range(_POOL):
            if src != dst:
                pool[dst] = mix(pool[dst], hashmix(pool[src]))
    for src in range(_POOL, k):
        for dst in range(_POOL):
            pool[dst] = mix(pool[dst], hashmix(entropy[:, src]))
    return np.stack(pool, axis=1)


def _state64(pool: np.ndarray, n_words: int) -> np.ndarray:
    """``SeedSequence.generate_state(n_words, np.uint64)`` of each row of ``pool`` (shape (m, 4) uint32):
    2 n_words 32-bit words read as little-endian 64-bit pairs; shape (m, n_words) uint64."""
    h, w32 = _INIT_B, []
    for i in range(2 * n_words):
        v = pool[:, i % _POOL] ^ np.uint32(h)
        h = (h * _MULT_B) & _M32
        v = v * np.uint32(h)
        w32.append((v ^ (v >> np.uint32(16))).astype(np.uint64))
    return np.stack([w32[2 * i] | (w32[2 * i + 1] << np.uint64(32)) for i in range(n_words)], axis=1)


def seed_states(seed: int, samples) -> list[tuple[int, int]]:
    """The PCG64 ``(state, inc)`` of ``default_rng([seed, s])`` for each ``s`` of ``samples``.

    Parameters
    ----------
    seed : int
        Whole number >= 0.
    samples : sequence of int
        Sample numbers, each in [0, 2**32) (one entropy word).

    Returns
    -------
    list of (int, int)
        128-bit state and increment after ``pcg_setseq_128_srandom_r``.
    """
    words = _words(seed)
    entropy = np.empty((len(samples), len(words) + 1), np.uint32)
    entropy[:, :len(words)] = words
    entropy[:, len(words)] = samples
    out = []
    for s0, s1, i0, i1 in _state64(_pools(entropy), 4).tolist():
        inc = ((((i0 << 64) | i1) << 1) | 1) & _M128
        state = (inc + ((s0 << 64) | s1)) & _M128  # one step from 0, plus the initial state
        out.append(((state * _PCG_MULT + inc) & _M128, inc))
    return out


class SampleStream:
    """The doubles of ``np.random.default_rng([seed, sample]).random()``, one after another.

    Parameters
    ----------
    state, inc : int
        The generator's 128-bit PCG64 state and increment (:func:`seed_states`).
    """

    __slots__ = ("_state", "_inc")

    def __init__(self, state: int, inc: int):
        self._state, self._inc = state, inc

    def random(self, n: int) -> list[float]:
        """The next ``n`` doubles in [0, 1): ``(next_uint64 >> 11) * 2**-53`` each (PCG64's XSL-RR output)."""
        out, state, inc = [], self._state, self._inc
        for _ in range(n):
            state = (state * _PCG_MULT + inc) & _M128
            x = ((state >> 64) ^ state) & _M64
            rot = state >> 122
            x = ((x >> rot) | (x << (64 - rot))) & _M64
            out.append((x >> 11) * _DOUBLE)
        self._state = state
        return out


class _NumpyStream:
    """NumPy's own generator behind :class:`SampleStream`'s interface (for the draws the pure form lacks)."""

    __slots__ = ("rng",)

    def __init__(self, seed: int, sample: int):
        self.rng = np.random.default_rng([seed, sample])

    def random(self, n: int) -> list[float]:
        """The next ``n`` doubles in [0, 1) of the generator."""
        return self.rng.random(n).tolist()


class Streams:
    """The random streams of a sweep's samples, seeded a block of samples at a time (:func:`seed_states`).

    Parameters
    ----------
    seed : int
        ``sweep.monte_carlo.seed``.
    dists : iterable of str
        The distributions in draw order: all ``"uniform"`` gives :class:`SampleStream` (the pure form),
        any other NumPy's generator.
    samples : int
        The sweep's samples per grid point (a block is at most this many).
    block : int
        Samples seeded together (at most).
    """

    def __init__(self, seed: int, dists, samples: int, block: int = 1024):
        self.seed, self.block, self.pure = seed, max(1, min(block, samples)), all(d == "uniform" for d in dists)
        self._first, self._states = None, []

    def __call__(self, s: int):
        """The stream of sample ``s`` (a fresh one on each call: its draws start at the beginning)."""
        if not self.pure or s >= 1 << 32:
            return _NumpyStream(self.seed, s)
        first = s - s % self.block
        if first != self._first:
            self._first, self._states = first, seed_states(self.seed, range(first, min(first + self.block, 1 << 32)))
        return SampleStream(*self._states[s - first])


def uniform(rng, low: tuple, high: tuple) -> list[float]:
    """``Generator.uniform(low, high)`` of equal-length ``low`` and ``high``: ``low + (high - low) * u``
    per element, ``u`` the stream's next doubles (NumPy's ``random_uniform``, the same IEEE operations).

    Raises
    ------
    OverflowError
        When ``high - low`` overflows, as NumPy's ``uniform`` does.
    """
    span = [hi - lo for lo, hi in zip(low, high)]
    if not all(math.isfinite(r) for r in span):
        raise OverflowError("Range exceeds valid bounds")
    return [lo + r * u for lo, r, u in zip(low, span, rng.random(len(low)))]


def normal(rng, mean: tuple, std: tuple) -> list[float]:
    """``Generator.normal(mean, std)`` (NumPy's generator: only a ``_NumpyStream`` draws it)."""
    return [float(x) for x in np.asarray(rng.rng.normal(mean, std), float).reshape(len(mean))]
