"""The air the Drift flies in: steady wind, Dryden turbulence and 1-cosine discrete gusts.

Steady wind: a constant NED velocity of the air mass [m/s] (the direction it blows towards,
not the meteorological "from"), the same everywhere.

Continuous turbulence: the Dryden form of MIL-F-8785C, sec. 3.7.2-3.7.3 (also MIL-HDBK-1797,
app. A, and its low-altitude model), for the low-altitude band h < 1000 ft, with h [ft]:

    scale lengths  L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    intensities    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

W20 is the wind speed at 20 ft: 15 / 30 / 45 kt for light / moderate / severe turbulence.
MIL-HDBK-1797 writes the v and w spectra with L_v = L_u / 2 and L_w = h / 2 and 2L in the
formulas; the spectra are the same, so the 8785C form is used. The one-sided spectra in the
spatial frequency Omega [rad/m] (omega = Omega V [rad/s], Phi(omega) = Phi(Omega) / V):

    Phi_u = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)
    Phi_v = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2     (w alike)
    Phi_p = sigma_w^2 / (V L_w) 0.8 (pi L_w / (4 b))^(1/3) / (1 + (4 b omega / (pi V))^2)
    Phi_q = (omega / V)^2 / (1 + (4 b omega / (pi V))^2) Phi_w(omega)
    Phi_r = (omega / V)^2 / (1 + (3 b omega / (pi V))^2) Phi_v(omega)

b the wingspan. The forming filters of the standard (driven by white noise whose one-sided
spectrum in omega is 1, i.e. E[n(t) n(t + tau)] = pi delta(tau)):

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u / V) s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v / V) s) / (1 + (L_v / V) s)^2  (w alike)
    H_p(s) = sigma_w sqrt(0.8 / V) (pi / (4 b))^(1/6) / (L_w^(1/3) (1 + (4 b / (pi V)) s))
    H_q(s) = -(s / V) / (1 + (4 b / (pi V)) s) H_w(s)
    H_r(s) = +(s / V) / (1 + (3 b / (pi V)) s) H_v(s)

The signs of q_g and r_g follow Etkin ("Dynamics of Atmospheric Flight", 1972, sec. 13.5):
q_g = -dw_g/dx and r_g = dv_g/dx along the frozen field the aircraft flies through at V, so the
tail sees the relative rates q - q_g and r - r_g; the standard leaves the sign to the user.
p_g has its own noise; v and r share one, w and q share one.

Discretisation: each filter is a linear system dx = A x dt + B dW driven by that white noise;
its exact discrete equivalent at the simulator's step dt is x[k+1] = Phi x[k] + w[k] with
Phi = expm(A dt) and w[k] ~ N(0, Q), Q = integral_0^dt expm(A t) B pi B^T expm(A t)^T dt (Van
Loan's matrix exponential). The filters are strictly proper, so the samples y[k] = C x[k] have
exactly the statistics of the continuous process at the instants k dt (no discretisation error;
the sampled spectrum is the continuous one folded at the Nyquist frequency). The state starts
from the stationary covariance (the continuous Lyapunov equation), so there is no transient.

The stream: the filters are formed at the fixed airspeed V = `AirSettings.airspeed` and altitude
`AirSettings.altitude` (the Taylor frozen-field assumption at the mean flight condition; the Drift
flies near 22 m/s and a constant height), which keeps them time-invariant and exactly
discretisable. The normals come from the `numpy.random.Generator` given to `Air`: first 8 for
the initial state, then blocks of `BLOCK` x 8 per `BLOCK` steps, so a seed gives the same stream
at a dt in every process, however the steps are read. Gust velocities are in body FRD axes (as
Beard & McLain, ch. 4.4, apply them; MIL-HDBK-1797 aligns u_g with the mean wind at low
altitude, which for the near-level Drift differs only by the heading-to-wind angle).

Discrete gusts: the 1-cosine shape of MIL-F-8785C sec. 3.7.5, v = v_m / 2 (1 - cos(pi x / d_m))
over the distance x flown (at V) from the gust's start, rising over the gradient distance d_m,
held at v_m for `hold` metres, then falling back over d_m (hold = inf: the standard's rise and
stay). A row of the stream, shape (9,): [w_n w_e w_d u_g v_g w_g p_g q_g r_g], the steady wind
NED [m/s], gust velocity body FRD [m/s], gust rates body FRD [rad/s], held over one step.
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.linalg import expm, solve_continuous_lyapunov

from mi_fdm.errors import FdmError
from mi_fdm.params import DRIFT

FOOT = 0.3048  # [m]
KNOT = 1852.0 / 3600.0  # [m/s]
W20 = {'light': 15.0 * KNOT, 'moderate': 30.0 * KNOT, 'severe': 45.0 * KNOT}  # [m/s]
INTENSITIES = ('none', *W20)
LOW_ALTITUDE_MIN = 10.0 * FOOT  # [m] below it L_w = h shrinks towards 0
LOW_ALTITUDE_MAX = 1000.0 * FOOT  # [m] top of the standard's low-altitude band
BLOCK = 4096  # steps of one block of the stream
ROW = 9  # [w_n w_e w_d u_g v_g w_g p_g q_g r_g]
_STATES = 8  # filter states: u 1, v + r 3, w + q 3, p 1


class AirSettingsError(FdmError):
    """Air settings out of range (bad intensity name, negative length, bad altitude...)."""


@dataclass(frozen=True)
class DiscreteGust:
    """A 1-cosine gust (MIL-F-8785C 3.7.5) in body FRD axes; see the module docstring."""

    start: float  # [s] simulated time the gust begins
    length: float  # [m] gradient distance d_m, flown from zero to the peak
    amplitude: tuple[float, float, float]  # [m/s] peak gust velocity [u_g v_g w_g], body FRD
    hold: float = 0.0  # [m] distance flown at the peak; inf: the standard's rise and stay

    def __post_init__(self) -> None:
        object.__setattr__(self, 'amplitude', tuple(float(a) for a in self.amplitude))
        if len(self.amplitude) != 3 or not all(math.isfinite(a) for a in self.amplitude):
            raise AirSettingsError(f'gust amplitude must be 3 finite [m/s], got {self.amplitude}')
        if not (math.isfinite(self.start) and self.start >= 0.0):
            raise AirSettingsError(f'gust start must be >= 0 s, got {self.start}')
        if not (math.isfinite(self.length) and self.length > 0.0):
            raise AirSettingsError(f'gust length must be > 0 m, got {self.length}')
        if not self.hold >= 0.0:
            raise AirSettingsError(f'gust hold must be >= 0 m, got {self.hold}')


@dataclass(frozen=True)
class AirSettings:
    """Steady wind, Dryden turbulence and discrete gusts (module docstring). Calm by default.

    A scale length of 0 takes the standard's value at `altitude`; a negative one is an error.
    """

    wind_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m/s] air-mass velocity, NED
    turbulence: str = 'none'  # none, light, moderate or severe (W20 15, 30, 45 kt)
    altitude: float = 50.0  # [m] height above ground the scales and intensities are taken at
    airspeed: float = 22.0  # [m/s] mean airspeed V the filters and gusts are formed at
    wingspan: float = DRIFT.wing_span  # [m] b of the rotational terms
    length_u: float = 0.0  # [m] L_u; 0: the standard's
    length_v: float = 0.0  # [m] L_v; 0: the standard's
    length_w: float = 0.0  # [m] L_w; 0: the standard's
    gusts: tuple[DiscreteGust, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, 'wind_ned', tuple(float(w) for w in self.wind_ned))
        object.__setattr__(self, 'gusts', tuple(self.gusts))
        if self.turbulence not in INTENSITIES:
            raise AirSettingsError(f'turbulence {self.turbulence!r} is not one of '
                                   f'{", ".join(INTENSITIES)}')
        if len(self.wind_ned) != 3 or not all(math.isfinite(w) for w in self.wind_ned):
            raise AirSettingsError(f'wind_ned must be 3 finite [m/s], got {self.wind_ned}')
        for name in ('length_u', 'length_v', 'length_w'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise AirSettingsError(f'{name} must be >= 0 m (0: the standard\'s), '
                                       f'got {value}')
        for name in ('airspeed', 'wingspan'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise AirSettingsError(f'{name} must be > 0, got {value}')
        if self.turbulence != 'none' and not (
                LOW_ALTITUDE_MIN <= self.altitude <= LOW_ALTITUDE_MAX):
            raise AirSettingsError(
                f'altitude {self.altitude} m is outside the low-altitude turbulence model '
                f'({LOW_ALTITUDE_MIN:g}-{LOW_ALTITUDE_MAX:g} m, 10-1000 ft)')
        if not all(isinstance(g, DiscreteGust) for g in self.gusts):
            raise AirSettingsError('gusts must be DiscreteGust objects')

    @property
    def calm(self) -> bool:
        """No wind, no turbulence, no gust: the flight model runs its still-air kernel."""
        return (self.turbulence == 'none' and not self.gusts
                and all(w == 0.0 for w in self.wind_ned))

    def scale_lengths(self) -> tuple[float, float, float]:
        """(L_u, L_v, L_w) [m]: the overrides, else MIL-F-8785C low altitude at `altitude`."""
        standard = low_altitude_scales(self.altitude)
        return tuple(given or default for given, default in zip(
            (self.length_u, self.length_v, self.length_w), standard, strict=True))

    def intensities(self) -> tuple[float, float, float]:
        """(sigma_u, sigma_v, sigma_w) [m/s] of `turbulence` at `altitude` (0 when none)."""
        if self.turbulence == 'none':
            return 0.0, 0.0, 0.0
        return low_altitude_intensities(self.altitude, W20[self.turbulence])


def low_altitude_scales(altitude: float) -> tuple[float, float, float]:
    """MIL-F-8785C low-altitude scale lengths (L_u, L_v, L_w) [m] at height `altitude` [m]."""
    h = altitude / FOOT
    lu = h / (0.177 + 0.000823 * h) ** 1.2
    return lu * FOOT, lu * FOOT, h * FOOT


def low_altitude_intensities(altitude: float, w20: float) -> tuple[float, float, float]:
    """MIL-F-8785C low-altitude intensities (sigma_u, sigma_v, sigma_w) [m/s] at `altitude` [m]
    for the wind speed at 20 ft `w20` [m/s]."""
    h = altitude / FOOT
    sigma_w = 0.1 * w20
    sigma_u = sigma_w / (0.177 + 0.000823 * h) ** 0.4
    return sigma_u, sigma_u, sigma_w


def dryden_psd(settings: AirSettings, omega: np.ndarray) -> np.ndarray:
    """One-sided Dryden spectra (6, n) of [u v w p q r] at omega [rad/s] (module docstring);
    [(m/s)^2 / (rad/s)] and [(rad/s)^2 / (rad/s)]; integrates to the variance over [0, inf)."""
    w = np.asarray(omega, dtype=float)
    V, b = settings.airspeed, settings.wingspan
    lu, lv, lw = settings.scale_lengths()
    su, sv, sw = settings.intensities()

    def vertical(sigma: float, length: float) -> np.ndarray:
        x = (length * w / V) ** 2
        return sigma ** 2 * length / (math.pi * V) * (1.0 + 3.0 * x) / (1.0 + x) ** 2

    phi_u = su ** 2 * 2.0 * lu / (math.pi * V) / (1.0 + (lu * w / V) ** 2)
    phi_v, phi_w = vertical(sv, lv), vertical(sw, lw)
    phi_p = (sw ** 2 / (V * lw) * 0.8 * (math.pi * lw / (4.0 * b)) ** (1.0 / 3.0)
             / (1.0 + (4.0 * b * w / (math.pi * V)) ** 2))
    phi_q = (w / V) ** 2 / (1.0 + (4.0 * b * w / (math.pi * V)) ** 2) * phi_w
    phi_r = (w / V) ** 2 / (1.0 + (3.0 * b * w / (math.pi * V)) ** 2) * phi_v
    return np.array([phi_u, phi_v, phi_w, phi_p, phi_q, phi_r])


@dataclass(frozen=True)
class FormingFilters:
    """The exact discrete forming filters at step dt: x[k+1] = phi x[k] + noise_root n[k],
    outputs [u_g v_g w_g p_g q_g r_g] = output x[k], n[k] ~ N(0, I_8); x[0] = initial_root n."""

    phi: np.ndarray  # (8, 8)
    noise_root: np.ndarray  # (8, 8) a square root of the discrete noise covariance Q
    initial_root: np.ndarray  # (8, 8) a square root of the stationary covariance
    output: np.ndarray  # (6, 8)
    stationary: np.ndarray  # (8, 8) stationary covariance of the state


def _psd_root(matrix: np.ndarray) -> np.ndarray:
    """Symmetric square root of a positive semi-definite matrix (round-off negatives -> 0)."""
    values, vectors = np.linalg.eigh(0.5 * (matrix + matrix.T))
    return vectors * np.sqrt(np.clip(values, 0.0, None))


def _state_space(numerators: tuple, denominator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Controllable canonical (A, B, C) of strictly proper transfer functions num_i(s) / den(s)
    with one input (coefficients highest power first)."""
    den = np.asarray(denominator, dtype=float)
    den = den / den[0]
    n = len(den) - 1
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = np.zeros((len(numerators), n))
    for i, num in enumerate(numerators):
        num = np.asarray(num, dtype=float) / denominator[0]
        if len(num) > n:
            raise ValueError('transfer function not strictly proper')
        C[i, n - len(num):] = num
    return A, B, C


def forming_filters(settings: AirSettings, dt: float) -> FormingFilters:
    """The Dryden forming filters of `settings` discretised exactly at dt [s] (module doc)."""
    V, b = settings.airspeed, settings.wingspan
    lu, lv, lw = settings.scale_lengths()
    su, sv, sw = settings.intensities()
    tq, tr = 4.0 * b / (math.pi * V), 3.0 * b / (math.pi * V)

    def second_order(sigma: float, length: float, tau: float, sign: float):
        t = length / V
        k = sigma * math.sqrt(length / (math.pi * V))
        den = np.polymul(np.polymul([t, 1.0], [t, 1.0]), [tau, 1.0])
        velocity = k * np.polymul([math.sqrt(3.0) * t, 1.0], [tau, 1.0])
        rate = sign * k / V * np.polymul([math.sqrt(3.0) * t, 1.0], [1.0, 0.0])
        return _state_space((velocity, rate), den)

    blocks = [
        _state_space(([su * math.sqrt(2.0 * lu / (math.pi * V))],), [lu / V, 1.0]),
        second_order(sv, lv, tr, +1.0),
        second_order(sw, lw, tq, -1.0),
        _state_space(([sw * math.sqrt(0.8 / V) * (math.pi / (4.0 * b)) ** (1.0 / 6.0)
                       / lw ** (1.0 / 3.0)],), [tq, 1.0]),
    ]
    A = np.zeros((_STATES, _STATES))
    B = np.zeros((_STATES, 4))
    C = np.zeros((6, _STATES))
    # output rows of each block: u -> 0; v, r -> 1, 5; w, q -> 2, 4; p -> 3
    rows = ((0,), (1, 5), (2, 4), (3,))
    i = 0
    for j, ((a, bb, c), out) in enumerate(zip(blocks, rows, strict=True)):
        n = a.shape[0]
        A[i:i + n, i:i + n] = a
        B[i:i + n, j] = bb[:, 0]
        for row, c_row in zip(out, c, strict=True):
            C[row, i:i + n] = c_row
        i += n
    noise = math.pi * B @ B.T  # white-noise intensity pi: one-sided unit spectrum in omega
    van_loan = expm(np.block([[-A, noise], [np.zeros_like(A), A.T]]) * dt)
    phi = van_loan[_STATES:, _STATES:].T
    q = phi @ van_loan[:_STATES, _STATES:]
    stationary = solve_continuous_lyapunov(A, -noise)
    return FormingFilters(phi=phi, noise_root=_psd_root(q), initial_root=_psd_root(stationary),
                          output=C, stationary=stationary)


@njit(cache=True)
def _filter_block(phi: np.ndarray, root: np.ndarray, output: np.ndarray, state: np.ndarray,
                  noise: np.ndarray, out: np.ndarray) -> None:
    """Outputs out[k, 3:9] = output @ x[k], then x[k+1] = phi x[k] + root noise[k]; `state`
    (8,) is x at the block's first step on entry and after its last on return."""
    n = _STATES
    nxt = np.empty(n)
    for k in range(noise.shape[0]):
        for i in range(6):
            acc = 0.0
            for j in range(n):
                acc += output[i, j] * state[j]
            out[k, 3 + i] = acc
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += phi[i, j] * state[j] + root[i, j] * noise[k, j]
            nxt[i] = acc
        for i in range(n):
            state[i] = nxt[i]


def _gust_shape(x: np.ndarray, length: float, hold: float) -> np.ndarray:
    """1-cosine profile in [0, 1] over the distance flown x [m] (module docstring)."""
    rise = 0.5 * (1.0 - np.cos(np.pi * np.clip(x, 0.0, length) / length))
    fall_x = np.clip(x - length - hold, 0.0, length) if math.isfinite(hold) else 0.0 * x
    fall = 0.5 * (1.0 + np.cos(np.pi * fall_x / length))
    return np.where(x <= length, rise, fall) * (x >= 0.0)


class Air:
    """The seeded stream of the air, one row (9,) per simulator step (module docstring).

    `rng` is owned by the stream from here on: its state at construction is kept, so the stream
    can be re-read from step 0 (a simulator reset) or from any step (a checkpoint restore).
    """

    def __init__(self, settings: AirSettings, dt: float, rng: np.random.Generator) -> None:
        if not dt > 0.0:
            raise AirSettingsError(f'dt must be positive, got {dt}')
        self.settings = settings
        self.dt = float(dt)
        self._rng = rng
        self._rng_start = rng.bit_generator.state
        self._turbulent = settings.turbulence != 'none'
        self._filters = forming_filters(settings, dt) if self._turbulent else None
        self._wind = np.array(settings.wind_ned, dtype=np.float64)
        self._block = np.empty((BLOCK, ROW))
        self._block_index = -1
        self._state = np.zeros(_STATES)
        self.rewind()

    @classmethod
    def from_seed(cls, settings: AirSettings, dt: float, seed: int) -> 'Air':
        """The stream of `seed` (numpy.random.default_rng(seed)): the same in every process."""
        return cls(settings, dt, np.random.default_rng(seed))

    @property
    def calm(self) -> bool:
        """True when every row is zero (`AirSettings.calm`)."""
        return self.settings.calm

    def rewind(self) -> None:
        """Back to step 0 of the stream (the generator back to its state at construction)."""
        self._rng.bit_generator.state = self._rng_start
        if self._turbulent:
            self._state[:] = self._filters.initial_root @ self._rng.standard_normal(_STATES)
        self._block_index = -1

    def _fill(self, index: int) -> None:
        if index < self._block_index or self._block_index < 0:
            self.rewind()
            self._next_block()
        while self._block_index < index:
            self._next_block()

    def _next_block(self) -> None:
        block = self._block
        block[:, 0:3] = self._wind
        if self._turbulent:
            f = self._filters
            _filter_block(f.phi, f.noise_root, f.output, self._state,
                          self._rng.standard_normal((BLOCK, _STATES)), block)
        else:
            block[:, 3:] = 0.0
        self._block_index += 1
        if self.settings.gusts:
            time = (self._block_index * BLOCK + np.arange(BLOCK)) * self.dt
            for gust in self.settings.gusts:
                shape = _gust_shape(self.settings.airspeed * (time - gust.start), gust.length,
                                    gust.hold)
                block[:, 3:6] += shape[:, None] * np.array(gust.amplitude)

    def sample(self, step: int) -> np.ndarray:
        """Row (9,) of step `step` >= 0 (a view, valid until the next call): the air over
        [step dt, (step + 1) dt)."""
        if step < 0:
            raise AirSettingsError(f'step must be >= 0, got {step}')
        index, offset = divmod(step, BLOCK)
        if index != self._block_index:
            self._fill(index)
        return self._block[offset]

    def rows(self, start: int, count: int) -> np.ndarray:
        """Rows (count, 9) of steps start .. start + count - 1 (a copy)."""
        out = np.empty((count, ROW))
        k = 0
        while k < count:
            step = start + k
            index, offset = divmod(step, BLOCK)
            self.sample(step)
            n = min(BLOCK - offset, count - k)
            out[k:k + n] = self._block[offset:offset + n]
            k += n
        return out
