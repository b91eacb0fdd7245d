"""The first-order hold's coefficients E = e^{ph}, α and β (module docstring of
`fmu_src.track_runtime.stepper`) against exact rational arithmetic: the exact formulas
of both runtimes, and the native runtime's derivation of a new step size from a kept one
(``native/curvetrack_hold.c``), which a host changing its step at every call runs at
every step."""

from __future__ import annotations

import subprocess
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from native_host import CC, SANITIZE, sanitizer_env

from fmu_src.native_build import NATIVE
from fmu_src.track_runtime import hold

HARNESS = Path(__file__).resolve().parent / "native" / "hold_values.c"
#: Terms of the exact series: |z| <= 5 leaves below 5^45/45! < 3e-25, relative to e^z
#: >= e^-5, below 1e-22.
TERMS = 45


def _cmul(a, b):
    return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


def _series_exact(z: complex, h: float = 1.0, terms: int = TERMS):
    """e^z, h φ₁ − h φ₂ and h φ₂ (φ₁ = Σ zⁿ/(n+1)!, φ₂ = Σ zⁿ/(n+2)!) of the double z
    and step h, in exact rationals, rounded once to complex doubles."""
    w = (Fraction(z.real), Fraction(z.imag))
    hq = Fraction(h)
    p = (Fraction(1), Fraction(0))
    e, s1, s2 = [Fraction(0)] * 2, [Fraction(0)] * 2, [Fraction(0)] * 2
    fact = 1  # n!
    for n in range(terms):
        for i in (0, 1):
            e[i] += p[i] / fact
            s1[i] += p[i] / (fact * (n + 1))
            s2[i] += p[i] / (fact * (n + 1) * (n + 2))
        fact *= n + 1
        p = _cmul(p, w)

    def c(v):
        return complex(float(v[0]), float(v[1]))

    return c(e), c([hq * (s1[i] - s2[i]) for i in (0, 1)]), c([hq * s2[i] for i in (0, 1)])


def _phi_exact(z: complex) -> tuple[complex, complex]:
    """φ₁ and φ₂ of the double z, exact, rounded once."""
    _, a, b = _series_exact(z)
    return a + b, b


def _hold_exact(p: complex, h: float, terms: int = TERMS) -> tuple[complex, complex, complex]:
    """(E, α, β) of pole p (1/s) and step h (s), exact for z = p h as both runtimes form
    it (a product in floating point), rounded once."""
    return _series_exact(complex(p.real * h, p.imag * h), h, terms)


def _rel(got, want) -> float:
    return abs(got - want) / abs(want)


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    """``tests/native/hold_values.c`` with the hold's C file, built C99 with -Wall -Wextra
    -pedantic -Werror and the sanitizers; runs the input text given, returns stdout."""
    exe = tmp_path_factory.mktemp("hold") / "hold_values"
    cmd = [CC, "-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-pedantic"]
    cmd += ["-Werror", *SANITIZE, f"-I{NATIVE}", str(HARNESS), str(NATIVE / "curvetrack_hold.c")]
    subprocess.run(cmd + ["-o", str(exe), "-lm"], check=True, capture_output=True, text=True)

    def run(text: str) -> list[list[float]]:
        res = subprocess.run(
            [str(exe)], input=text, capture_output=True, text=True, env=sanitizer_env()
        )
        assert res.returncode == 0 and "runtime error" not in res.stderr, res.stderr[-2000:]
        return [[float(x) for x in line.split()] for line in res.stdout.splitlines()]

    return run


def _small_z(rng, n: int) -> np.ndarray:
    """|z| from 1e-9 to just below the series threshold, any phase."""
    return 10 ** rng.uniform(-9, np.log10(0.999e-2), n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))


def test_phi_series_is_exact_to_the_last_bits():
    """Below |z| = 1e-2 both runtimes sum φ₁ and φ₂ by their series. With eight terms it
    leaves at most |z|⁸/9! < 3e-22 (the sum itself rounds to a few ulp): within 4e-16 of
    the exact values. The four terms it had left up to 8e-11 (|z|⁴/5! at 1e-2), which a
    derived step size, exact to 2^-56, showed up as the larger error."""
    z = _small_z(np.random.default_rng(3), 200)
    phi1, phi2 = hold._phi(z)
    for k, zk in enumerate(z):
        e1, e2 = _phi_exact(complex(zk))
        assert _rel(phi1[k], e1) < 4e-16 and _rel(phi2[k], e2) < 4e-16, zk


def test_native_exact_coefficients_equal_the_exact_values(harness):
    """ct_hold_exact (what every kept size of the native runtime starts from) against the
    exact values. Below |z| = 1e-2 (the series, as the Python runtime): within 4e-16 for E,
    α and β. Above, the closed forms: E and α to 2e-15 (a few ulp of their handful of
    operations; 1.2e-15 seen), while
    (e^z − 1 − z)/z² loses log2(2/|z|) bits to cancellation: β within 4e-16 · 4/|z|
    (the bound of the formula, not a tolerance of this test: 3.3e-14 seen at |z| = 0.02)."""
    rng = np.random.default_rng(7)
    h = 2e-5
    z = np.concatenate(
        (_small_z(rng, 60), 10 ** rng.uniform(-2, 0.6, 60) * np.exp(1j * rng.uniform(0.5, 2.6, 60)))
    )
    p = z / h
    got = harness("".join(f"exact {float(pk.real)!r} {float(pk.imag)!r} {h!r}\n" for pk in p))
    for pk, row in zip(p, got, strict=True):
        E, a, b = (complex(row[i], row[i + 1]) for i in (0, 2, 4))
        wE, wa, wb = _hold_exact(complex(pk), h)
        az = abs(pk * h)
        tol_b = 4e-16 if az < 1e-2 else 4e-16 * max(1.0, 4 / az)
        assert _rel(E, wE) < 2e-15 and _rel(a, wa) < max(2e-15, tol_b), (pk * h, _rel(a, wa))
        assert _rel(b, wb) < tol_b, (pk * h, _rel(b, wb))


@pytest.mark.parametrize("rel_step", [3e-9, 1e-6, 1e-4, 3e-3, 1.0 / 64])
def test_derived_coefficients_equal_the_exact_values(harness, rel_step):
    """A new step size h = h0 (1 ± rel_step) derived from the exact coefficients of h0
    (the anchor's, here exact values rounded once) by the series of ct_hold_series_last,
    for 40 poles with |p h0| from 1e-4 to 4 (CT_SERIES_PH, the series' reach, 4.0625 at
    h), any damping: E, α and β within 2e-15 of the exact values at h. The truncation
    leaves below 2^-56 by construction (the bound's constants are the minima of |φ₁| and
    |φ₂| on that disc); the rest is rounding of the dozen operations per coefficient
    (8e-16 seen). Steps of 3e-9 relative end the series at its first term (last 2), 1/64
    is the farthest an anchor reaches. A dropped term shows as 1e-9 or more."""
    rng = np.random.default_rng(int(rel_step * 1e9) % 1000 + 1)
    h0 = 2e-5
    mag = 10 ** rng.uniform(-4, np.log10(4.0), 40) / h0
    phase = rng.uniform(np.pi / 2 + 1e-3, np.pi, 40)  # Re p < 0: damped, as fitted poles
    p = mag * np.exp(1j * phase)
    for sign in (1.0, -1.0):
        h = h0 * (1.0 + sign * rel_step)
        lines = [f"derive {len(p)} {h0!r} {h!r}\n"]
        for pk in p:
            E0, a0, b0 = _hold_exact(complex(pk), h0)
            A0, B0 = a0 + b0, b0 * h0
            lines.append(
                " ".join(repr(float(x)) for x in (pk.real, pk.imag, E0.real, E0.imag,
                                                   A0.real, A0.imag, B0.real, B0.imag)) + "\n"
            )  # fmt: skip
        out = harness("".join(lines))
        last = int(out[0][0])
        assert 2 <= last <= 24
        if rel_step < 1e-8:
            assert last == 2
        for pk, row in zip(p, out[1:], strict=True):
            E, a, b = (complex(row[i], row[i + 1]) for i in (0, 2, 4))
            wE, wa, wb = _hold_exact(complex(pk), h)
            err = max(_rel(E, wE), _rel(a, wa), _rel(b, wb))
            assert err < 1e-15, (pk * h0, last, err)


def _derive(p: np.ndarray, h0: float, exact0, h: float):
    """(E, α, β) at h of the Python runtime's derivation from the anchor h0 with the
    anchor's coefficients ``exact0`` (three arrays like ``p``), one part of zero
    feedthrough weights (the feedthrough's own sum is tested through the steppers)."""
    anchor = hold._Anchor([(p, np.zeros((2, 1, p.size), dtype=complex))], h0, exact0)
    E, a, b, _ = anchor.at(h)
    return E, a, b


@pytest.mark.parametrize("rel_step", [3e-9, 1e-6, 1e-4, 3e-3, 1.0 / 64])
def test_python_derived_coefficients_equal_the_exact_values(rel_step):
    """The Python runtime's derivation of h = h0 (1 ± rel_step) (`hold.Anchors`: one
    product of the anchor's Taylor table, `hold.hold_series`, with the powers of δ), from
    the exact coefficients of h0 rounded once, for 40 poles with |p h0| from 1e-6 to 4 and
    any damping: E, α and β within 1.5e-15 of the exact values at h, as the native
    derivation above (9e-16 seen). The truncation after δ¹³ leaves below 5e-20 by
    construction (hold.DERIVE_TERMS); the rest is the rounding of the table's sums.
    1/64 is the farthest an anchor reaches (hold.ANCHOR_RHO). A dropped term shows as 1e-9
    or more."""
    rng = np.random.default_rng(int(rel_step * 1e9) % 1000 + 11)
    h0 = 2e-5
    mag = 10 ** rng.uniform(-6, np.log10(4.0), 40) / h0
    p = mag * np.exp(1j * rng.uniform(np.pi / 2 + 1e-3, np.pi, 40))  # Re p < 0
    exact0 = [np.array(c) for c in zip(*(_hold_exact(complex(pk), h0) for pk in p), strict=True)]
    for sign in (1.0, -1.0):
        h = h0 * (1.0 + sign * rel_step)
        got = _derive(p, h0, exact0, h)
        for k, pk in enumerate(p):
            want = _hold_exact(complex(pk), h)
            err = max(_rel(g[k], w) for g, w in zip(got, want, strict=True))
            assert err < 1.5e-15, (pk * h0, err)


def test_python_derivation_of_stiff_poles_is_as_good_as_the_exact_formula():
    """Poles with 4 < |p h0| ≤ 16 (hold.DERIVE_Z) are derived by the same series, which
    reaches |p h0 δ| = 1/4 there; stiffer ones are computed exactly at each size. The
    exact formula itself loses about log2|z| bits in α (α = h φ₁ − β, where h φ₁ and β
    nearly cancel for Re z ≪ −1), so the bound is |z| · 1e-15 against exact values (the
    rational series summed to 130 terms: 16¹³⁰/130! is far below 1e-30), and the derived
    coefficients may be no worse than twice the exact formula's own error plus 1e-15
    (5e-15 seen at |z| = 12)."""
    rng = np.random.default_rng(23)
    h0 = 2e-5
    z = 10 ** rng.uniform(np.log10(4.0), np.log10(40.0), 24)
    p = z / h0 * np.exp(1j * rng.uniform(np.pi / 2 + 1e-3, np.pi, 24))
    exact0 = hold.hold_coefficients(p, h0)
    for h in (h0 * (1 + 1e-6), h0 * (1 - 1 / 64), h0 * (1 + 1 / 64)):
        got, formula = _derive(p, h0, exact0, h), hold.hold_coefficients(p, h)
        for k, pk in enumerate(p):
            want = _hold_exact(complex(pk), h, terms=130)
            err = max(_rel(g[k], w) for g, w in zip(got, want, strict=True))
            own = max(_rel(f[k], w) for f, w in zip(formula, want, strict=True))
            az = abs(pk * h0)
            assert err < max(1e-15 * az, 2 * own + 1e-15), (az, err, own)
