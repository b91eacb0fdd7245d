"""Response to harmonic loads moving along the curved track (paper Section 5).

A unit force ``e^{iω_F t}`` (vertical at A or lateral at B) moves at speed ``v`` and is at
``z0`` at ``t = 0``. Every response frequency ω corresponds to one wavenumber
``κ = (ω − ω_F)/v``, so no κ integral is needed for spectra (`periodic.moving_transfer`).

Conventions
-----------
* Fourier transform ``û(ω) = ∫ u(t) e^{−iωt} dt``, two-sided; spectra are in m·s/N (per
  newton of load amplitude) and velocity spectra in m/N.
* Time histories are for the real load ``cos(ω_F t)`` (the real part of the response to
  ``e^{iω_F t}``). The *velocity amplitude* is the modulus of the complex velocity, i.e. the
  envelope of the local harmonic vibration (for ``f_load = 0`` it is ``|v(t)|``).
* Vertical positive downward, lateral positive outward; positions in metres from a fastener.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arguments import count, real
from .beam import PLANES, free_waves, plane_operator
from .channels import channel_names
from .csvfile import track_lines, write_csv
from .params import Track
from .periodic import moving_pairs, moving_transfer
from .railhead import DIRECTIONS, check_direction, railhead_vectors
from .receptance import (
    F_MAX_HZ,
    F_MIN_HZ,
    as_float_array,
    check_position,
    check_positions,
    finite_result,
)
from .supports import refuse_support_changes

#: Default number of frequency points of a time history.
DEFAULT_N_FREQ = 4096
#: Upper bounds of the size arguments, checked before anything is allocated: spectrum
#: points of a history (`history_grid`), load harmonics n of `moving_transfer_harmonics`
#: (each a κ quadrature per frequency) and the wavenumber range κ_max (rad/m; a rail-head
#: bending wave at 1 MHz is below 1e4 rad/m).
MAX_N_FREQ = 2**22
MAX_MOVING_HARMONICS = 200
MAX_KAPPA = 1e6


def lowest_phase_speed(track: Track) -> float:
    """The lowest phase speed ``ω/k`` (m/s) of the free waves of the rail on its foundation,
    over both planes, every branch and every real wavenumber: the critical speed of a load
    moving along the track (below it no free wave travels with the load, so the moving-load
    response is a forced, local one).

    The fasteners are smeared into a foundation of ``k/L`` per metre and damping is left
    out; for a Euler–Bernoulli beam on such a foundation this is the classical
    ``(4 s EI / m²)^{1/4}`` (s the foundation stiffness per metre, m the mass per metre).
    A second layer is smeared the same way, with the sleepers as two more DOFs of mass
    ``m_s/L`` between the pad and the ballast (their motion adds inertia to the low branch,
    which lowers the critical speed). The sleepers on their springs also make a branch of
    local vibration near ``√((k_p + k_b)/m_s)`` at every wavenumber, whose ``ω/k`` falls
    monotonically to zero as k grows: no wave is carried there (and the ballast damps it).
    So the phase speeds that count are the stationary ones, the interior minima of each
    branch's ``ω/k`` over k, where a wave travels with the load (group speed equal to phase
    speed); without a second layer the lowest of them is the global minimum. Evaluated on
    4000 log-spaced wavenumbers from 1e-3 to 1e3 rad/m, which brackets the minimum (at
    ``k = (s/EI)^{1/4}``, of order 1–10 rad/m) for any physical track.
    """
    from .beam import PLANES, SUPPORT_DOFS, plane_operator

    k = np.geomspace(1e-3, 1e3, 4000)
    best = math.inf
    for plane in PLANES:
        op = plane_operator(track, plane)
        Kr = (
            op.K0.real[None]
            + k[:, None, None] * op.D1[None]
            + (k**2)[:, None, None] * op.D2.real[None]
        )
        M = list(op.M)
        springs = []  # (rail DOF, sleeper DOF or None, pad, ballast) per metre
        for col, dof in enumerate(SUPPORT_DOFS):
            kp = op.k_support[col] / op.L
            if op.m_sleeper is None:
                springs.append((dof, None, kp, 0.0))
                continue
            kb, ms = op.k_base[col] / op.L, op.m_sleeper[col] / op.L
            if (kp + kb) / ms > 1e6 * kp / op.M[dof]:
                # A sleeper far stiffer than the rail on its pad follows the rail
                # quasi-statically (error ~ (ω/ω_s)² < 1e-6); as an explicit DOF its huge
                # frequency would cost the eigensolver the rail's digits. Series springs,
                # plus the sleeper's kinetic share of the mass.
                share = kp / (kp + kb)
                springs.append((dof, None, kp * (1.0 - share), 0.0))
                M[dof] += ms * share**2
            else:
                springs.append((dof, len(M), kp, kb))
                M.append(ms)
        K = np.zeros((k.size, len(M), len(M)), dtype=complex)
        K[:, :3, :3] = Kr
        for dof, s_dof, kp, kb in springs:
            K[:, dof, dof] += kp
            if s_dof is not None:
                K[:, dof, s_dof] -= kp
                K[:, s_dof, dof] -= kp
                K[:, s_dof, s_dof] += kp + kb
        s = 1.0 / np.sqrt(np.array(M))
        w2 = np.linalg.eigvalsh(s[None, :, None] * K * s[None, None, :])
        c = np.sqrt(np.clip(w2, 0.0, None)) / k[:, None]  # (k, branch)
        stationary = (c[1:-1] < c[:-2]) & (c[1:-1] <= c[2:])
        if np.any(stationary):
            best = min(best, float(c[1:-1][stationary].min()))
    if not math.isfinite(best):
        raise ValueError("no free wave of the track has a stationary phase speed below 1e3 rad/m")
    return best


def check_rolling_speed(track: Track, speed: object, top_frequency: float) -> float:
    """The speed (m/s) of contacts rolling on ``track``, checked for a rolling-contact model
    whose table ends at ``top_frequency`` (Hz): above 0 and at most 0.8 × the critical
    speed (`lowest_phase_speed`), where the moving-load harmonics are smooth in frequency
    and a causal fit of them holds; and the fastener-passing frequency v/L below the top of
    the table, so that the table holds at least harmonic 1. ValueError naming the limit
    otherwise."""
    v = check_speed(speed)
    limit = 0.8 * lowest_phase_speed(track)
    if v > limit:
        raise ValueError(
            f"speed = {v:g} m/s is above 0.8 x the lowest free-wave phase speed of the track "
            f"({limit:.4g} m/s); allowed: 0 < speed <= {limit:.4g} m/s"
        )
    fp = v / track.L
    if fp >= top_frequency:
        raise ValueError(
            f"speed = {v:g} m/s gives a fastener-passing frequency v/L = {fp:.4g} Hz at or "
            f"above the table's top frequency {top_frequency:g} Hz; allowed: speed < "
            f"{top_frequency * track.L:.4g} m/s"
        )
    return v


def check_speed(speed: object) -> float:
    """Return the load speed (m/s) as a float, or raise ValueError with the allowed range."""
    if isinstance(speed, (bool, np.bool_)):
        raise ValueError(f"speed must be a number in m/s, got {speed!r}")
    try:
        v = float(speed)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"speed must be a number in m/s, got {speed!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"speed must be finite and > 0 m/s, got {speed!r}")
    if v >= 1000.0:
        raise ValueError(
            f"speed = {v:g} m/s is outside the supported range (0, 1000) m/s; "
            "give it in m/s, not km/h"
        )
    return v


def check_load_frequency(f_load: object) -> float:
    """Return the load frequency (Hz, >= 0) as a float, or raise ValueError."""
    try:
        f = float(f_load)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"f_load must be a number in Hz, got {f_load!r}") from None
    if not (math.isfinite(f) and f >= 0):
        raise ValueError(f"f_load must be finite and >= 0 Hz, got {f_load!r}")
    return f


@dataclass(frozen=True)
class MovingLoad:
    """A unit harmonic rail-head force ``e^{iω_F t}`` moving at ``speed`` and the response
    direction observed: frequency ``f_load`` (Hz, >= 0), ``speed`` (m/s, > 0), ``load`` and
    ``response`` (``"vertical"`` or ``"lateral"``), position at t = 0 ``z0`` (m).
    Construction validates every field (ValueError naming it)."""

    f_load: float
    speed: float
    load: str
    response: str
    z0: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "speed", check_speed(self.speed))
        set_(self, "f_load", check_load_frequency(self.f_load))
        check_direction(self.load, "load")
        check_direction(self.response, "response")
        set_(self, "z0", check_position(self.z0, name="z0"))

    def description(self, z_obs: float) -> list[str]:
        """Header lines for files of this load's response at ``z_obs``."""
        return [
            f"moving load: unit {self.load} force cos(2 pi {self.f_load:g} t) at z = v t, "
            f"v = {self.speed:g} m/s; {self.response} response at z_obs = {z_obs:g} m",
            "Fourier convention U(w) = int u(t) exp(-i w t) dt; spectra per newton of load",
        ]


def _planes(track: Track, ml: MovingLoad):
    fl = railhead_vectors(track, ml.load)
    fr = railhead_vectors(track, ml.response)
    return [(p, fr[p], fl[p]) for p in PLANES if np.any(fl[p]) and np.any(fr[p])]


def _smeared_waves(track: Track, omega: float) -> np.ndarray:
    """Free wavenumbers of the track with its supports smeared out, at ``omega`` (rad/s)."""
    smeared = track.replace(support="continuous")
    w = max(abs(omega), 2 * np.pi * 1.0)
    return np.concatenate(
        [free_waves(plane_operator(smeared, p), np.array([w])).q[0] for p in PLANES]
    )


def doppler_resolution(track: Track, f_load: float, speed: float) -> tuple[float, float]:
    """Half-width (Hz) of the narrowest Doppler peak and the band (Hz) the peaks span.

    A wave of wavenumber ``q`` of the track (supports smeared) at the load frequency gives
    peaks at ``f_load ± v Re q / 2π`` of half-width ``v Im q / 2π``. Used to check that a
    frequency grid resolves them.
    """
    q = _smeared_waves(track, 2 * np.pi * f_load)
    propagating = q[np.abs(q.real) > np.abs(q.imag)]
    if propagating.size == 0:
        propagating = q
    width = speed * np.min(propagating.imag) / (2 * np.pi)
    band = speed * np.max(np.abs(propagating.real)) / (2 * np.pi)
    return float(width), float(band)


def _spectrum(track: Track, ml: MovingLoad, omega, kappa, z_obs):
    """``v·û`` at ``z_obs`` for paired (ω, κ), m/N; shape (F, Z)."""
    out = np.zeros((omega.size, z_obs.size), dtype=complex)
    for plane, fr, fl in _planes(track, ml):
        op = plane_operator(track, plane)
        out += moving_transfer(op, omega, kappa, z_obs, left=fr, right=fl)[..., 0, 0]
    return out * np.exp(1j * kappa * ml.z0)[:, None]


def moving_response(
    track: Track,
    *,
    f_load: float,
    speed: float,
    load: str,
    response: str,
    z_obs: float,
    freqs: object,
    z0: float = 0.0,
    check_grid: bool = True,
    support_changes: object = None,
) -> np.ndarray:
    """Spectrum of the displacement at ``z_obs`` while a unit harmonic load passes.

    Parameters
    ----------
    track : track parameters.
    f_load : load frequency (Hz, >= 0; 0 is a moving constant force).
    speed : load speed (m/s, > 0).
    load, response : ``"vertical"`` (A) or ``"lateral"`` (B).
    z_obs : observation point (m from a fastener).
    freqs : response frequencies (Hz), any non-zero real values (two-sided spectrum).
    z0 : load position at t = 0 (m).
    check_grid : warn (RuntimeWarning, with the step needed) when ``freqs`` is too coarse to
        resolve the Doppler peaks; pass False when evaluating isolated frequencies.

    Returns
    -------
    complex ndarray (len(freqs),): ``û(z_obs, ω)`` in m·s/N, ``û(ω) = ∫ u(t) e^{−iωt} dt``.
    """
    refuse_support_changes(support_changes, "Moving-load spectra")
    ml = MovingLoad(f_load, speed, load, response, z0)
    v, fF = ml.speed, ml.f_load
    zo = np.array([check_position(z_obs, name="z_obs")])
    f = np.atleast_1d(np.asarray(freqs, dtype=float))
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)):
        raise ValueError("freqs must be a non-empty 1-D array of finite frequencies (Hz)")
    if np.any(f == 0):
        raise ValueError("freqs must not contain 0 Hz (the static point of the spectrum)")
    if check_grid:
        _warn_if_coarse(track, fF, v, f)
    omega = 2 * np.pi * f
    kappa = (omega - 2 * np.pi * fF) / v
    with np.errstate(all="ignore"):  # overflow shows as a non-finite result, refused here
        u = _spectrum(track, ml, omega, kappa, zo)[:, 0] / v
    return finite_result(u, track, "the moving-load spectrum")


def _warn_if_coarse(track: Track, f_load: float, v: float, f: np.ndarray) -> None:
    width, band = doppler_resolution(track, f_load, v)
    half = 1.5 * band + 3 * width
    near = np.sort(f[np.abs(f - f_load) <= half])
    if near.size < 2:
        problem = f"has fewer than two points within the Doppler band {f_load:g} ± {half:.3g} Hz"
    elif np.max(np.diff(near)) > width:
        problem = (
            f"step {np.max(np.diff(near)):.3g} Hz near the load frequency is coarser "
            f"than the Doppler peak half-width {width:.3g} Hz"
        )
    else:
        return
    warnings.warn(
        f"frequency grid {problem} at {v:g} m/s: refine freqs to a step below {width:.3g} Hz",
        RuntimeWarning,
        stacklevel=3,
    )


@dataclass(frozen=True)
class MovingHistory:
    """Time history at a fixed rail point while a harmonic load passes.

    Attributes
    ----------
    t : (T,) times (s); the load is at ``z0 + v t``.
    displacement : (T,) real displacement (m/N) for the load ``cos(ω_F t)``.
    velocity : (T,) real velocity (m/(N·s)).
    velocity_amplitude : (T,) envelope of the velocity, modulus of the complex response.
    max_velocity_amplitude : maximum of ``velocity_amplitude`` (m/(N·s)).
    freqs, spectrum : the frequency grid (Hz) and displacement spectrum (m·s/N) used.
    load : the moving load; z_obs : the observation point (m).
    """

    t: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray
    velocity_amplitude: np.ndarray
    max_velocity_amplitude: float
    freqs: np.ndarray
    spectrum: np.ndarray
    load: MovingLoad
    z_obs: float

    def to_csv(self, folder: str | Path, track: Track) -> tuple[Path, Path]:
        """Write ``spectrum.csv`` (frequency, displacement spectrum, velocity spectrum
        modulus) and ``history.csv`` (time, displacement, velocity, velocity amplitude)
        into ``folder``; returns both paths."""
        folder = Path(folder)
        lines = ["curvetrack " + ln for ln in self.load.description(self.z_obs)]
        lines += track_lines(track)
        vel = np.abs(2j * np.pi * self.freqs * self.spectrum)
        spec = write_csv(
            folder / "spectrum.csv",
            lines,
            [
                "frequency_Hz",
                "re_m_s_per_N",
                "im_m_s_per_N",
                "abs_m_s_per_N",
                "velocity_abs_m_per_N",
            ],
            np.column_stack(
                [self.freqs, self.spectrum.real, self.spectrum.imag, np.abs(self.spectrum), vel]
            ),
        )
        hist = write_csv(
            folder / "history.csv",
            lines,
            [
                "time_s",
                "displacement_m_per_N",
                "velocity_m_per_s_per_N",
                "velocity_amplitude_m_per_s_per_N",
            ],
            np.column_stack([self.t, self.displacement, self.velocity, self.velocity_amplitude]),
        )
        return spec, hist


def history_grid(
    track: Track,
    f_load: float,
    speed: float,
    n_freq: int = DEFAULT_N_FREQ,
    kappa_max: float | None = None,
) -> np.ndarray:
    """Uniform two-sided frequency grid (Hz) for a moving-load time history.

    It spans ``f_load ± v κ_max / 2π`` with ``n_freq`` points placed half a step off
    ``f_load`` (so ``f_load = 0`` never samples 0 Hz). ``κ_max`` defaults to the larger of
    four sleeper-passing harmonics ``8π/L`` and three times the largest wavenumber of the
    (smeared) track at the load frequency.
    """
    count(n_freq, "n_freq", 16, MAX_N_FREQ)
    if kappa_max is None:
        q = _smeared_waves(track, 2 * np.pi * f_load)
        kappa_max = max(8 * np.pi / track.L, 3 * float(np.max(np.abs(q.real))))
    else:
        kappa_max = real(kappa_max, "kappa_max", 0.0, MAX_KAPPA, "rad/m", low_open=True)
    n = int(n_freq)
    dk = 2 * kappa_max / n
    kappa = (np.arange(n) - n / 2 + 0.5) * dk
    f = f_load + speed * kappa / (2 * np.pi)
    if np.min(np.abs(f)) < 1e-6 * speed * dk:
        f = f + 0.25 * speed * dk / (2 * np.pi)
    return f


def moving_history(
    track: Track,
    *,
    f_load: float,
    speed: float,
    load: str,
    response: str,
    z_obs: float,
    t: object,
    z0: float = 0.0,
    n_freq: int = DEFAULT_N_FREQ,
    kappa_max: float | None = None,
    support_changes: object = None,
) -> MovingHistory:
    """Displacement and velocity at ``z_obs`` over the times ``t`` (s) by inverse transform.

    The spectrum is sampled on `history_grid` and summed as ``u(t) = (1/2π) Σ û e^{iωt} Δω``.
    The sum is periodic in t with period ``2π/Δω``; times farther than 40 % of that period
    from the passage of ``z_obs`` raise ValueError naming the remedy (raise ``n_freq``).
    """
    refuse_support_changes(support_changes, "Moving-load histories")
    ml = MovingLoad(f_load, speed, load, response, z0)
    v, fF, z0 = ml.speed, ml.f_load, ml.z0
    zo = check_position(z_obs, name="z_obs")
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    if tt.ndim != 1 or tt.size == 0 or not np.all(np.isfinite(tt)):
        raise ValueError("t must be a non-empty 1-D array of finite times (s)")
    f = history_grid(track, fF, v, n_freq, kappa_max)
    omega = 2 * np.pi * f
    dw = omega[1] - omega[0]
    period = 2 * np.pi / dw
    t_pass = (zo - z0) / v
    if np.max(np.abs(tt - t_pass)) > 0.4 * period:
        raise ValueError(
            f"times reach {np.max(np.abs(tt - t_pass)):.3g} s from the passage at "
            f"{t_pass:.3g} s, beyond 40 % of the synthesis period {period:.3g} s: raise "
            f"n_freq (now {n_freq}) or shorten t"
        )
    kappa = (omega - 2 * np.pi * fF) / v
    spec = _spectrum(track, ml, omega, kappa, np.array([zo]))[:, 0] / v
    disp_c = np.zeros(tt.size, dtype=complex)
    vel_c = np.zeros(tt.size, dtype=complex)
    step = max(1, int(4e6 // omega.size))
    for s in range(0, tt.size, step):
        e = np.exp(1j * np.outer(tt[s : s + step], omega)) * (dw / (2 * np.pi))
        disp_c[s : s + step] = e @ spec
        vel_c[s : s + step] = e @ (1j * omega * spec)
    amp = np.abs(vel_c)
    return MovingHistory(
        t=tt,
        displacement=disp_c.real,
        velocity=vel_c.real,
        velocity_amplitude=amp,
        max_velocity_amplitude=float(amp.max()),
        freqs=f,
        spectrum=spec,
        load=ml,
        z_obs=zo,
    )


@dataclass(frozen=True)
class LoadPointHarmonics:
    """Response at the moving load point, ``u(z0 + vt, t) = e^{iω_F t} Σ_k A_k e^{ikΩt}``.

    Attributes
    ----------
    k : (2n+1,) harmonic orders −n..n.
    A : (2n+1,) complex amplitudes (m/N).
    Omega : sleeper-passing circular frequency ``2πv/L`` (rad/s).
    kappa_points : number of κ points of the final quadrature.
    """

    k: np.ndarray
    A: np.ndarray
    Omega: float
    kappa_points: int


def load_point_harmonics(
    track: Track,
    *,
    f_load: float,
    speed: float,
    load: str,
    response: str,
    n_harmonics: int,
    z0: float = 0.0,
    rtol: float = 1e-4,
    kappa_max: float | None = None,
    support_changes: object = None,
) -> LoadPointHarmonics:
    """Sleeper-passing harmonics of the response at the moving load point (m/N): the
    one-contact, one-frequency case of `moving_transfer_harmonics` (see there for the
    quadrature), for the ``load`` and ``response`` directions."""
    refuse_support_changes(support_changes, "Moving-load harmonics")
    check_direction(load, "load")
    check_direction(response, "response")
    res = moving_transfer_harmonics(
        track,
        [check_load_frequency(f_load)],
        speed=speed,
        contacts=[check_position(z0, name="z0")],
        n_harmonics=n_harmonics,
        rtol=rtol,
        kappa_max=kappa_max,
    )
    i, j = DIRECTIONS.index(response), DIRECTIONS.index(load)
    return LoadPointHarmonics(
        k=res.n, A=res.A[0, :, i, j], Omega=res.Omega, kappa_points=res.kappa_points
    )


@dataclass(frozen=True)
class MovingHarmonics:
    """Harmonic transfer of wheels moving together along the track (m/N).

    Contacts ``j`` move at ``speed``, contact j at ``contacts[j] + v t``. For forces
    ``F_b(t) = e^{iωt}`` on channel b the displacement on channel a (at its moving contact)
    is ``u_a(t) = Σ_n A[f, n, a, b] e^{i(ω + nΩ)t}``, ``Ω = 2πv/L``, ``ω = 2π freqs[f]``.
    Channels are ``channels.channel_names(len(contacts))``: vertical at A (positive
    downward), lateral at B (positive outward), per contact.

    Attributes
    ----------
    freqs : (F,) load frequencies (Hz, >= 0); for ``−ω`` use ``A_n(−ω) = conj(A_{−n}(ω))``.
    n : (2N+1,) harmonic orders −N..N.
    A : (F, 2N+1, m, m) complex transfer coefficients (m/N).
    channels, contacts (m), speed (m/s), Omega (rad/s), kappa_points (largest quadrature).
    """

    freqs: np.ndarray
    n: np.ndarray
    A: np.ndarray
    channels: list[str]
    contacts: np.ndarray
    speed: float
    Omega: float
    kappa_points: int


def moving_transfer_harmonics(
    track: Track,
    freqs: object,
    *,
    speed: float,
    contacts: object,
    n_harmonics: int,
    rtol: float = 1e-4,
    kappa_max: float | None = None,
    support_changes: object = None,
) -> MovingHarmonics:
    """Harmonic transfer coefficients ``A[f, n, a, b]`` between moving contacts (m/N).

    ``A_n = (1/2π) ∫ F_n(κ) dκ`` (`periodic.moving_pairs`, with the offset ``z_a − z_b``
    between the response and the load contact) by adaptive Gauss–Kronrod quadrature on
    ``|κ| ≤ κ_max``, all frequencies in one batch, to ``rtol·max|A|`` at each frequency
    (``_harmonics_all``). The ``1/κ²`` tail of the n = 0 point terms
    beyond ``κ_max`` (the Timoshenko shear kink under the load) is added in closed form to
    leading order; for the terms between two contacts the tail oscillates as ``e^{−iκd}``
    and is smaller by ``1/(κ_max d)`` (below 1e-3 of it for d ≥ 2.5 m), so it is left out.
    ``κ_max`` defaults to the larger of ``2π(N + 8)/L`` and 300 rad/m. Vertical and lateral
    channels, contacts and planes are all coupled (cross terms included).
    """
    refuse_support_changes(support_changes, "Moving-load harmonics")
    f = as_float_array(freqs, "freqs", "a frequency or 1-D array of frequencies in Hz")
    if f.ndim != 1 or f.size == 0 or not np.all(np.isfinite(f)) or f.min() < 0:
        raise ValueError("freqs must be a non-empty 1-D array of finite frequencies >= 0 Hz")
    if f.max() > F_MAX_HZ:
        raise ValueError(f"freqs must be <= {F_MAX_HZ:g} Hz, got {f.max():g} Hz")
    v = check_speed(speed)
    z = check_positions(contacts, name="contacts")
    N = count(n_harmonics, "n_harmonics", 0, MAX_MOVING_HARMONICS)
    real(rtol, "rtol", 1e-10, 0.1)
    kmax = (
        max(2 * np.pi * (N + 8) / track.L, 300.0)
        if kappa_max is None
        else real(kappa_max, "kappa_max", 0.0, MAX_KAPPA, "rad/m", low_open=True)
    )
    harmonics = np.arange(-N, N + 1)
    vec = {d: railhead_vectors(track, d) for d in DIRECTIONS}
    planes = []
    for plane in PLANES:
        vecs = np.column_stack([vec[d][plane] for d in DIRECTIONS])  # (3, 2)
        if np.any(vecs):
            planes.append((plane_operator(track, plane), vecs))
    with np.errstate(all="ignore"):  # overflow shows as a non-finite result, refused below
        A, used = _harmonics_all(2 * np.pi * f, v, z, harmonics, planes, kmax, rtol)
    return MovingHarmonics(
        freqs=f,
        n=harmonics,
        A=finite_result(A, track, "the moving-load harmonics"),
        channels=channel_names(z.size),
        contacts=z,
        speed=v,
        Omega=2 * np.pi * v / track.L,
        kappa_points=int(used.max()),
    )


# Gauss–Kronrod 7/15 nodes and weights on [−1, 1] (QUADPACK, Piessens et al. 1983):
# the Kronrod nodes, and the Gauss weights at the odd ones.
_XGK = np.array(
    [
        0.991455371120812639206854697526329,
        0.949107912342758524526189684047851,
        0.864864423359769072789712788640926,
        0.741531185599394439863864773280788,
        0.586087235467691130294144845693013,
        0.405845151377397166906606412076961,
        0.207784955007898467600689403773245,
        0.0,
    ]
)
_WGK = np.array(
    [
        0.022935322010529224963732008058970,
        0.063092092629978553290700663189204,
        0.104790010322250183839876322541518,
        0.140653259715525918745189590510238,
        0.169004726639267902826583426598550,
        0.190350578064785409913256402421014,
        0.204432940075298892414161999234649,
        0.209482141084727828012999174891714,
    ]
)
_WG = np.array(
    [
        0.129484966168869693270611432679082,
        0.279705391489276667901467771423780,
        0.381830050505118944950369775488975,
        0.417959183673469387755102040816327,
    ]
)
GK_NODES = np.concatenate([-_XGK[:-1], _XGK[::-1]])  # 15 nodes, ascending
GK_WEIGHTS = np.concatenate([_WGK[:-1], _WGK[::-1]])
G_WEIGHTS = np.zeros(15)
G_WEIGHTS[1::2] = np.concatenate([_WG[:-1], _WG[::-1]])
GK_PAIR = np.stack([GK_WEIGHTS, G_WEIGHTS]).astype(complex)  # both rules in one product
#: Initial κ intervals on [−κ_max, κ_max] and the most a frequency may use.
GK_START, GK_MAX_INTERVALS = 32, 8192


def _harmonics_all(wF, v, z, harmonics, planes, kmax, rtol):
    """(A[f, n, a, b], κ points used per frequency) for load frequencies ``wF`` (rad/s).

    Adaptive Gauss–Kronrod (7/15) on ``[−κ_max, κ_max]``, all frequencies in one batch: an
    interval is accepted when its Kronrod–Gauss difference is below its share (by length) of
    ``rtol·max|A|`` at its frequency, else halved. The integrand is sharp only where the
    line ``ω = ω_F + vκ`` crosses a free-wave branch, so the intervals concentrate there.
    """
    m, nc = 2 * z.size, z.size
    # (load contact j at z_j, response contact i at the offset z_i − z_j), j major.
    pairs = np.array([[z[j], z[i] - z[j]] for j in range(nc) for i in range(nc)])
    shape = (harmonics.size, m, m)

    def integrand(omega: np.ndarray, kappa: np.ndarray) -> np.ndarray:
        out = np.empty((kappa.size, *shape), dtype=complex)
        # The same array as [f, k, i, a, j, b] (channel 2i + a, 2j + b): the planes' sum
        # is written through it once per chunk, one strided pass where adding each plane
        # to a zeroed array took three. The planes are summed in their own (contiguous)
        # layout, the same additions in the same order, so the table is the same to the
        # last bit (the default rolling model file compared whole).
        split = out.reshape(kappa.size, harmonics.size, nc, 2, nc, 2)
        for s in range(0, kappa.size, 2048):
            sl = slice(s, s + 2048)
            each = (
                moving_pairs(op, omega[sl], kappa[sl], harmonics, pairs, left=vecs, right=vecs)
                for op, vecs in planes
            )
            vals = next(each)  # (F, P, K, 2, 2), pair p = (i, j) as above
            for v in each:
                vals += v
            # [f, j, i, k, a, b] -> [f, k, i, a, j, b].
            split[sl] = vals.reshape(-1, nc, nc, harmonics.size, 2, 2).transpose(0, 3, 2, 4, 1, 5)
        return out

    F = wF.size
    # Equal intervals, plus an edge where ω = ω_F + vκ = 0: the hysteretic loss factor
    # changes sign there, so the integrand jumps.
    q, lo, hi = [], [], []
    for f_i, w in enumerate(wF):
        edges = np.linspace(-kmax, kmax, GK_START + 1)
        k0 = -w / v
        if -kmax < k0 < kmax and not np.any(np.isclose(edges, k0)):
            edges = np.sort(np.append(edges, k0))
        q += [f_i] * (edges.size - 1)
        lo.append(edges[:-1])
        hi.append(edges[1:])
    q, lo, hi = np.array(q), np.concatenate(lo), np.concatenate(hi)
    total = np.zeros((F, *shape), dtype=complex)  # accepted intervals
    points = np.zeros(F, dtype=int)
    while q.size:
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        kappa = (mid[:, None] + half[:, None] * GK_NODES[None, :]).ravel()
        omega = np.repeat(wF[q], GK_NODES.size) + v * kappa
        # Free waves are singular at ω = 0 itself (an interval edge, never a node); nodes
        # closer than the solver's lowest frequency are evaluated there.
        floor = 2 * np.pi * F_MIN_HZ
        omega = np.where(np.abs(omega) < floor, np.where(omega < 0, -floor, floor), omega)
        vals = integrand(omega, kappa).reshape(q.size, GK_NODES.size, *shape)
        KG = GK_PAIR @ vals.reshape(q.size, GK_NODES.size, -1)  # (Q, 2, n·m·m)
        K = half[:, None, None, None] * KG[:, 0].reshape(q.size, *shape)
        G = half[:, None, None, None] * KG[:, 1].reshape(q.size, *shape)
        err = np.abs(K - G).reshape(q.size, -1).max(axis=1)
        np.add.at(points, q, GK_NODES.size)
        estimate = total.copy()
        np.add.at(estimate, q, K)
        scale = np.abs(estimate).reshape(F, -1).max(axis=1)
        ok = err <= rtol * scale[q] * half / kmax
        capped = ~ok & (points[q] >= GK_MAX_INTERVALS * GK_NODES.size)
        if np.any(capped):
            warnings.warn(
                f"moving-load harmonics did not converge to rtol={rtol} at "
                f"{np.unique(wF[q[capped]]) / (2 * np.pi)} Hz",
                RuntimeWarning,
                stacklevel=3,
            )
        done = ok | capped
        np.add.at(total, q[done], K[done])
        q, lo, hi = q[~done], lo[~done], hi[~done]
        mids = 0.5 * (lo + hi)
        q = np.repeat(q, 2)
        lo, hi = np.stack([lo, mids], 1).ravel(), np.stack([mids, hi], 1).ravel()
    A = total / (2 * np.pi)

    # Leading-order tail of the n = 0 point terms: D(−κ)⁻¹ ≈ [κ² (d± D2 − v² M)]⁻¹.
    zero = harmonics == 0
    for f_i, w in enumerate(wF):
        tail = np.zeros((2, 2), dtype=complex)
        for op, vecs in planes:
            for sgn in (1.0, -1.0):
                d = op.damping(np.array([w + sgn * v * kmax]))[0]
                lead = d * op.D2 - v**2 * np.diag(op.M)
                tail += vecs.T @ np.linalg.solve(lead, vecs) / kmax
        for i in range(z.size):
            A[f_i, zero, 2 * i : 2 * i + 2, 2 * i : 2 * i + 2] += tail / (2 * np.pi)
    return A, points
