"""Time-domain plant: the modal deck model stepped sample by sample, exact ZOH discretization.

The model (modal deck, four physical stays, self-excited and buffeting loads, the output
vector) is bridge_plant.modal's ModalModel; this module discretizes it per mean wind and
steps it, with the ram work, sensor noise, slack and divergence bookkeeping.

Discretization: the model's continuous x' = A x + B u (x = [q, q'], u = [S_1..S_4, F_1..F_N,
M_1..M_N]) by the exact zero-order hold [[Ad, Bd], [0, I]] = expm([[A, B], [0, 0]] dt). The mean
wind is quantized to `wind_quantum_mps` (default 0.01 m/s) for the aerodynamic terms and the
discretization is cached per quantized wind value (LRU), so a slowly varying storm
re-discretizes only when the wind moves by one quantum.

Sample k (time t_k = k dt) holds the state x_k, the loads F_k held over [t_k, t_k+1) and the
ram displacement in effect at t_k (the command that was applied over the previous interval:
the ram is a zero-order hold). Outputs at sample k (acceleration from the equations of motion
at that sample, tension T0 + dT) use exactly these; `step(S)` then holds S over
[t_k, t_k+1). The output vector is the model's (bridge_plant.modal: REP-103, z up; its rows
are named by the ROW_* slices there). Ram displacement S keeps its thesis meaning (positive
adds stay elongation, i.e. tension).

Ram power: the ram moves the stay end in a step from S_old to S_new at t_k with nu fixed, so
its energy is exactly -integral T dS = -(T(S_old) + T(S_new))/2 (S_new - S_old) (eq 104,
Phi = -T dS/dt); mean power = accumulated energy / simulated time.

Measured and true outputs: `y` (and `y_list`) are the TRUE outputs of sample k, derived from
the state; they drive everything physical or statistical: the ram work and power, slack
events, divergence detection, and the simulator's sigma_Z. `y_measured` (`y_measured_list`)
are what the sensors report: the true outputs through the optional `sensor_noise` model
(bridge_plant.sensors: white noise, bias, quantization per channel; its own random stream, so
the buffeting and the true response of a passive run do not change when it is turned on).
Everything a sensor would report reads them: `outputs()` (what the plant node publishes and
the simulated bag records), the tendon models and the simulator's records. With the noise off
(the default) `y_measured` IS `y`, so every number is what it was without the model.

Validity: every sample where |dT| >= T0 on a stay is a slack event (eq 1-7), counted per stay
with its first time. Divergence: when any anchorage or midspan displacement exceeds
`divergence_limit_m` (or is not finite) the step is not committed, `divergence` records time
and wind, and the plant refuses to step further; no NaN or inf is ever output.

Plain module: no ROS import.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import scipy.linalg
import scipy.signal

from bridge_graph.contract import CABLES
from bridge_plant.bridge import Bridge
from bridge_plant.buffeting import BuffetingSynthesizer
from bridge_plant.modal import (
    CHANNEL_ROWS,
    N_OUTPUTS,
    ROW_ACC,
    ROW_DISP,
    ROW_DT,
    ROW_VEL,
    ROW_VZ,
    ROW_Z,
    ModalModel,
)
from bridge_plant.sensors import SensorNoise, SensorNoiseConfig
from bridge_plant.wind import WindSchedule, as_schedule

# ------------------------------------------------------------------------------------------
# Discretization
# ------------------------------------------------------------------------------------------


def zoh_discretize(A: np.ndarray, Bm: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization: Ad = e^(A dt), Bd = int_0^dt e^(A s) ds B.

    Evaluated through the eigen-decomposition A = V diag(lam) V^-1 (Ad = V e^(lam dt) V^-1,
    Bd = V diag((e^(lam dt) - 1)/lam) V^-1 B; rounding-level equal to the augmented matrix
    exponential, tested) because it is ~20x cheaper than scipy.linalg.expm on these small
    matrices when the BLAS thread pool is contended; falls back to expm of the augmented
    matrix [[A, B], [0, 0]] dt when V is ill-conditioned (near-defective A).
    """
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e6:
        Vi = np.linalg.inv(V)
        z = lam * dt_s
        e = np.exp(z)
        small = np.abs(z) < 1e-6
        zs = np.where(small, 1.0, z)
        phi1 = np.where(small, dt_s * (1.0 + z / 2.0 + z * z / 6.0), (e - 1.0) / zs * dt_s)
        Ad = ((V * e) @ Vi).real
        Bd = ((V * phi1) @ (Vi @ Bm)).real
        return Ad, Bd
    return zoh_discretize_expm(A, Bm, dt_s)


def zoh_discretize_expm(
    A: np.ndarray, Bm: np.ndarray, dt_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretization (Ad, Bd) via one augmented matrix exponential."""
    nx, nu = Bm.shape
    big = np.zeros((nx + nu, nx + nu))
    big[:nx, :nx] = A
    big[:nx, nx:] = Bm
    e = scipy.linalg.expm(big * dt_s)
    return e[:nx, :nx].copy(), e[:nx, nx:].copy()


@dataclass
class _Discrete:
    """Cached per-wind matrices."""

    u_mps: float
    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    D: np.ndarray
    ABd: np.ndarray  # [Ad Bd], acting on [x; u]
    CD: np.ndarray  # [C D], acting on [x; u]
    _eig: tuple[Any, ...] | None = None


# ------------------------------------------------------------------------------------------
# Outputs
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AnchorageSample:
    """One anchorage at one sample (REP-103: z up; SI)."""

    displacement_m: float
    velocity_mps: float
    acceleration_mps2: float
    tension_n: float  # T0 + dT
    ram_displacement_m: float  # S in effect at this sample (positive adds tension)
    slack: bool  # |dT| >= T0 at this sample


@dataclass(frozen=True)
class PlantOutputs:
    """Everything an instrumented bridge reports at sample k (time t_s)."""

    k: int
    t_s: float
    wind_mean_mps: float  # scheduled mean wind at deck height
    wind_model_mps: float  # quantized value used by the aerodynamic terms
    wind_u_mps: float  # longitudinal fluctuation u' at midspan, deck height
    wind_w_mps: float  # vertical fluctuation w' (see buffeting module for what it is)
    anchorage: dict[str, AnchorageSample]
    z_left_m: float
    z_right_m: float
    vz_left_mps: float
    vz_right_mps: float
    g_m: tuple[float, ...]  # modal bending coordinates (thesis sign, down)
    f_rad: tuple[float, ...]  # modal torsion coordinates


@dataclass(frozen=True)
class Divergence:
    """Why and when the plant stopped."""

    t_s: float
    k: int
    wind_mps: float
    reason: str


@dataclass
class SlackReport:
    """Slack events (|dT| >= T0) per stay: sample count and first time (s)."""

    count: dict[str, int] = field(default_factory=lambda: dict.fromkeys(CABLES, 0))
    first_t_s: dict[str, float | None] = field(default_factory=lambda: dict.fromkeys(CABLES, None))

    @property
    def total(self) -> int:
        """Total number of (sample, stay) slack events."""
        return sum(self.count.values())


# ------------------------------------------------------------------------------------------
# Plant
# ------------------------------------------------------------------------------------------


class LoadSource(Protocol):
    """A buffeting load source: one row of 2N + 2 values per sample (F_1..F_N, M_1..M_N, u',
    w'), as BuffetingSynthesizer gives."""

    def take(self) -> np.ndarray: ...

    def take_many(self, n: int) -> np.ndarray: ...


class Plant:
    """The simulated bridge, stepped one sample at a time (deterministic for a seed).

    plant = Plant(bridge, rate_hz=200, seed=1, wind=45.0)   # or wind=WindSchedule(...)
    out = plant.outputs()             # sample k
    plant.step({"a_left": 0.0, ...})  # hold these ram displacements (m) over [t_k, t_k+1)

    `buffeting=False` (or a custom source with `.take() -> array` of 2N + 2 values per
    sample: F_1..F_N, M_1..M_N, u', w') disables or replaces the synthesized loads.
    `initial_state` (length 4N: q then q') starts from a non-zero state (free vibration).
    `sensor_noise` (default off) is the noise of the measured outputs (module docstring:
    `y` true, `y_measured` and `outputs()` measured); its stream is seeded from `seed`.
    """

    def __init__(
        self,
        bridge: Bridge,
        rate_hz: float = 200.0,
        seed: int = 0,
        wind: WindSchedule | float = 0.0,
        modes: Sequence[int] = (1,),
        buffeting: bool | LoadSource | None = True,
        divergence_limit_m: float = 10.0,
        wind_quantum_mps: float = 0.01,
        initial_state: Sequence[float] | None = None,
        cache_size: int = 256,
        sensor_noise: SensorNoiseConfig | None = None,
    ) -> None:
        if not (rate_hz > 0.0 and math.isfinite(rate_hz)):
            raise ValueError(f"rate must be a positive number of Hz, got {rate_hz}")
        if not divergence_limit_m > 0.0:
            raise ValueError(f"divergence limit must be > 0 m, got {divergence_limit_m}")
        if not wind_quantum_mps > 0.0:
            raise ValueError(f"wind quantum must be > 0 m/s, got {wind_quantum_mps}")
        self.bridge = bridge
        self.model = ModalModel(bridge, modes)
        self.rate_hz = float(rate_hz)
        self.dt_s = 1.0 / self.rate_hz
        self.seed = int(seed)
        self.wind = as_schedule(wind)
        self._wind_const = self.wind.is_constant
        self.divergence_limit_m = float(divergence_limit_m)
        self.wind_quantum_mps = float(wind_quantum_mps)
        self._cache: OrderedDict[int, _Discrete] = OrderedDict()
        self._cache_size = int(cache_size)
        nx = 2 * self.model.n_q
        self._nx = nx
        # [x; u] buffers (current sample and scratch), u = [S in effect, F, M of sample k]
        self._xu = np.zeros(nx + self.model.n_in)
        self._xu2 = np.zeros(nx + self.model.n_in)
        if initial_state is not None:
            x0 = np.asarray(initial_state, dtype=float)
            if x0.shape != (nx,):
                raise ValueError(f"initial_state must have {nx} values, got {x0.shape}")
            self._xu[:nx] = x0
        self.k = 0
        self.t0_n = float(bridge.dead_load_tension_n)
        n_load = self.model.n_q + 2
        if buffeting is True:
            self.loads: LoadSource = BuffetingSynthesizer(
                bridge,
                self.rate_hz,
                self.seed,
                self.wind,
                modes=self.model.modes,
                wind_quantum_mps=self.wind_quantum_mps,
            )
        elif buffeting is False or buffeting is None:
            self.loads = _ZeroLoads(n_load)
        else:
            self.loads = buffeting
        self.energy_j = 0.0
        self.peak_power_w = 0.0
        self._power_sq_sum = 0.0
        self.slack = SlackReport()
        self.divergence: Divergence | None = None
        self._nq = self.model.n_q
        self._load_row = np.asarray(self.loads.take(), dtype=float)
        self._xu[nx + 4 :] = self._load_row[: self._nq]
        self._disc = self._discrete_for(self.wind(0.0))
        self.sensor_noise = SensorNoiseConfig.off() if sensor_noise is None else sensor_noise
        self._noise = (
            None
            if self.sensor_noise.is_off
            else SensorNoise(self.sensor_noise, self.rate_hz, self.seed, CHANNEL_ROWS, N_OUTPUTS)
        )
        #: true outputs of sample k (rows as in ModalModel.output_matrices)
        self.y = self._disc.CD @ self._xu
        #: self.y as a list of python floats
        self.y_list: list[float] = self.y.tolist()
        self._measure()
        self._check_slack(self.y, 0.0)

    @property
    def x(self) -> np.ndarray:
        """State [q, q'] of sample k (thesis signs; a copy)."""
        return self._xu[: self._nx].copy()

    @property
    def ram(self) -> np.ndarray:
        """Ram displacements S (m) in effect at sample k, CABLES order (a copy)."""
        return self._xu[self._nx : self._nx + 4].copy()

    # -- discretization cache --------------------------------------------------------------
    def _quantize(self, u_mps: float) -> int:
        return int(round(u_mps / self.wind_quantum_mps))

    def _discrete_for(self, u_mps: float) -> _Discrete:
        key = self._quantize(u_mps)
        d = self._cache.get(key)
        if d is None:
            uq = key * self.wind_quantum_mps
            A, Bm = self.model.continuous(uq)
            Ad, Bd = zoh_discretize(A, Bm, self.dt_s)
            C, D = self.model.output_matrices(uq)
            d = _Discrete(uq, Ad, Bd, C, D, np.hstack([Ad, Bd]), np.hstack([C, D]))
            self._cache[key] = d
            if len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(key)
        return d

    def discrete_matrices(self, u_mps: float) -> tuple[np.ndarray, np.ndarray]:
        """(Ad, Bd) used at mean wind u (m/s) (after quantization)."""
        d = self._discrete_for(u_mps)
        return d.Ad, d.Bd

    # -- state -----------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        """Time of the current sample, s."""
        return self.k * self.dt_s

    @property
    def noisy(self) -> bool:
        """True when the measured outputs differ from the true ones (sensor noise on)."""
        return self._noise is not None

    def _measure(self) -> None:
        """Set y_measured (and its list) from y: the sensors' reading of the current sample."""
        if self._noise is None:
            #: measured outputs of sample k (what the sensors report; IS self.y without noise)
            self.y_measured = self.y
            #: self.y_measured as a list of python floats
            self.y_measured_list = self.y_list
        else:
            self.y_measured = self._noise.measure(self.y)
            self.y_measured_list = self.y_measured.tolist()

    @property
    def diverged(self) -> bool:
        """True once the response exceeded the divergence limit (plant stopped)."""
        return self.divergence is not None

    @property
    def mean_power_w(self) -> float:
        """Mean ram power so far, sum over the 4 cables of -T dS/dt (W)."""
        return self.energy_j / self.t_s if self.k > 0 else 0.0

    @property
    def rms_power_w(self) -> float:
        """RMS of the per-step instantaneous power -sum T dS/dt (W)."""
        return math.sqrt(self._power_sq_sum / self.k) if self.k > 0 else 0.0

    def ram_vector(self, ram: Mapping[str, float] | Sequence[float] | None) -> np.ndarray:
        """Ram displacements (m) as an array in CABLES order.

        None or a cable missing from a mapping holds that cable's current ram (the last
        command: what a lockstep node does for a tendon that is not running or timed out).
        Raises KeyError for an unknown cable id, ValueError for non-finite values.
        """
        current = self._xu[self._nx : self._nx + 4]
        if ram is None:
            return current.copy()
        if isinstance(ram, Mapping):
            unknown = set(ram) - set(CABLES)
            if unknown:
                raise KeyError(f"unknown cable(s) {sorted(unknown)}; expected {CABLES}")
            s = np.array(
                [float(ram[c]) if c in ram else float(current[i]) for i, c in enumerate(CABLES)]
            )
        else:
            s = np.asarray(ram, dtype=float)
            if s.shape != (4,):
                raise ValueError(f"ram displacements: expected 4 values, got {s.shape}")
        if not np.all(np.isfinite(s)):
            raise ValueError("ram displacements must be finite")
        return s

    # -- stepping --------------------------------------------------------------------------
    def step(self, ram: Mapping[str, float] | Sequence[float] | np.ndarray | None = None) -> bool:
        """Hold ram displacements (m; dict cable->S or 4 values) over [t_k, t_k+1), advance.

        ram=None (or a cable missing from the dict) holds the previous command. A numpy
        array of 4 values is taken as is (fast path, not validated). Returns True when the
        step was taken, False when the plant has diverged (the state stays at the last good
        sample and `divergence` says when and why).
        """
        if self.divergence is not None:
            return False
        nx = self._nx
        xu, xu2 = self._xu, self._xu2
        if ram is not None:
            s_new = ram if isinstance(ram, np.ndarray) else self.ram_vector(ram)
            s_old = xu[nx : nx + 4]
            ds = s_new - s_old
            if ds.any():
                # T at the jump (nu fixed) is linear in S: exact work of the ram step.
                t_old = self.t0_n + self.y[ROW_DT]
                e = -float(np.dot(t_old + (0.5 * self.model.k_axial) * ds, ds))
                self.energy_j += e
                p = abs(e) * self.rate_hz
                self._power_sq_sum += p * p
                if p > self.peak_power_w:
                    self.peak_power_w = p
                xu[nx : nx + 4] = s_new
        d = self._disc
        xu2[:nx] = d.ABd @ xu
        xu2[nx : nx + 4] = xu[nx : nx + 4]
        row = self.loads.take()
        xu2[nx + 4 :] = row[: self._nq]
        k1 = self.k + 1
        d_next = d if self._wind_const else self._discrete_for(self.wind(k1 * self.dt_s))
        y = d_next.CD @ xu2
        lim = self.divergence_limit_m
        yl = y.tolist()  # python floats: cheaper checks than numpy calls on a short vector
        disp = yl[ROW_DISP] + yl[ROW_Z]
        finite = math.isfinite(sum(yl))
        if not (finite and max(disp) < lim and min(disp) > -lim):
            t_next = k1 * self.dt_s
            self.divergence = Divergence(
                t_s=t_next,
                k=k1,
                wind_mps=self.wind(t_next),
                reason=f"response exceeded {lim:g} m (divergence/flutter)"
                if finite
                else "non-finite response",
            )
            # the last good sample stays; the loads consumed are not rewound (plant stopped)
            return False
        self._xu, self._xu2 = xu2, xu
        self._load_row = row
        self._disc = d_next
        self.y = y
        self.y_list = yl
        self._measure()
        self.k = k1
        dts = yl[ROW_DT]
        if max(dts) >= self.t0_n or min(dts) <= -self.t0_n:
            self._check_slack(y, k1 * self.dt_s)
        return True

    def _check_slack(self, y: np.ndarray, t_s: float) -> None:
        dt = y[ROW_DT]
        if np.any(np.abs(dt) >= self.t0_n):
            for c, name in enumerate(CABLES):
                if abs(dt[c]) >= self.t0_n:
                    self.slack.count[name] += 1
                    if self.slack.first_t_s[name] is None:
                        self.slack.first_t_s[name] = t_s

    # -- outputs ---------------------------------------------------------------------------
    def wind_now(self) -> tuple[float, float, float]:
        """(scheduled mean wind, u', w') at the current sample, m/s: what PlantOutputs and the
        wind topic carry."""
        row = self._load_row
        nq = self.model.n_q
        return self.wind(self.t_s), float(row[nq]), float(row[nq + 1])

    def slack_flags(self) -> np.ndarray:
        """Per cable (order CABLES), whether the stay is slack: the model's validity flag,
        |dT| >= T0 on the true tension (bool array of 4)."""
        return np.array(self._slack(), dtype=bool)

    def _slack(self) -> list[bool]:
        """slack_flags() as python bools, from the true outputs' python floats."""
        t0 = self.t0_n
        return [abs(dt) >= t0 for dt in self.y_list[ROW_DT]]

    def outputs(self, measured: bool = True) -> PlantOutputs:
        """The instrumented-bridge outputs of the current sample k (REP-103 signs).

        measured=True (what the sensors report, y_measured) or False (the true outputs, y).
        The slack flag is the model's validity flag on the true tension either way; the ram
        displacement, modal coordinates and wind are the plant's own (not sensor channels).
        """
        # python floats (y_list, y_measured_list): cheaper to read than numpy elements
        yl = self.y_measured_list if measured else self.y_list
        N = self.model.n_modes
        disp, vel, acc, dt = yl[ROW_DISP], yl[ROW_VEL], yl[ROW_ACC], yl[ROW_DT]
        t0 = self.t0_n
        slack = self._slack()  # on the true tension, measured or not
        ram = self._xu[self._nx : self._nx + 4].tolist()
        anch = {
            name: AnchorageSample(
                displacement_m=disp[c],
                velocity_mps=vel[c],
                acceleration_mps2=acc[c],
                tension_n=t0 + dt[c],
                ram_displacement_m=ram[c],
                slack=slack[c],
            )
            for c, name in enumerate(CABLES)
        }
        z_left, z_right = yl[ROW_Z]
        vz_left, vz_right = yl[ROW_VZ]
        mean, u, w = self.wind_now()
        q = self._xu[: 2 * N].tolist()
        return PlantOutputs(
            k=self.k,
            t_s=self.t_s,
            wind_mean_mps=mean,
            wind_model_mps=self._disc.u_mps,
            wind_u_mps=u,
            wind_w_mps=w,
            anchorage=anch,
            z_left_m=z_left,
            z_right_m=z_right,
            vz_left_mps=vz_left,
            vz_right_mps=vz_right,
            g_m=tuple(q[:N]),
            f_rad=tuple(q[N:]),
        )

    # -- fast path for passive rams ----------------------------------------------------------
    def run_passive(self, n_steps: int, ram: Sequence[float] | None = None) -> np.ndarray:
        """Advance n_steps with the rams held fixed; return the TRUE outputs of samples k+1..

        An array (n_done, N_OUTPUTS) (rows as in ModalModel.output_matrices), n_done < n_steps when
        the response diverged; evaluated block-wise, equal to `step` up to rounding (see
        `_run_passive_block`). It is the first array of `run_passive_measured`, which draws
        the sensor noise of these samples either way.
        """
        return self.run_passive_measured(n_steps, ram)[0]

    def run_passive_measured(
        self, n_steps: int, ram: Sequence[float] | np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance n_steps with the rams held fixed; return (true, measured) outputs of k+1..

        The measured array IS the true one with the sensor noise off; with it on, the noise of
        these samples is drawn in sample order, the numbers `step` would draw.
        """
        s = np.zeros(4) if ram is None else np.asarray(ram, dtype=float)
        if self.divergence is not None or n_steps <= 0:
            empty = np.zeros((0, N_OUTPUTS))
            return empty, empty
        if np.any(s != self.ram):  # a ram jump: take it with the exact stepper
            self.step(s)
            if self.divergence is not None:
                empty = np.zeros((0, N_OUTPUTS))
                return empty, empty
            first = self.y[None, :].copy()
            first_m = self.y_measured[None, :].copy()
            Y, Ym = self.run_passive_measured(n_steps - 1, s)
            Y = np.vstack([first, Y])
            return Y, (Y if self._noise is None else np.vstack([first_m, Ym]))
        Y = self._run_passive_block(n_steps, s)
        if self._noise is None:
            self._measure()  # y_measured is the new y
            return Y, Y
        Ym = self._noise.measure(Y)
        if Ym.shape[0]:
            self.y_measured = Ym[-1].copy()
            self.y_measured_list = self.y_measured.tolist()
        return Y, Ym

    def _run_passive_block(self, n_steps: int, s: np.ndarray) -> np.ndarray:
        """The true outputs of run_passive for rams s equal to the current ones (n_steps > 0).

        Same model and discretization as `step`, evaluated block-wise: each run of samples
        with one quantized wind is propagated in the eigenbasis of Ad with
        scipy.signal.lfilter (exact up to rounding, ~1e-12 relative; `step` is the
        bit-exact reference). Returns an array (n_done, N_OUTPUTS) of output vectors (rows as in
        ModalModel.output_matrices); n_done < n_steps when the response diverged.
        """
        n_q = self.model.n_q
        rows = np.asarray(self.loads.take_many(n_steps), dtype=float)
        # inputs of samples k .. k+n-1 (loads of sample k already in self._u)
        U = np.empty((n_steps, self.model.n_in))
        U[:, :4] = s
        U[0, 4:] = self._xu[self._nx + 4 :]
        U[1:, 4:] = rows[:-1, :n_q]
        times = (self.k + np.arange(n_steps + 1)) * self.dt_s
        keys = self.wind_keys(times)
        X = np.empty((n_steps + 1, self._nx))
        X[0] = self._xu[: self._nx]
        i = 0
        while i < n_steps:
            j = i + 1
            while j < n_steps and keys[j] == keys[i]:
                j += 1
            d = self._discrete_for(keys[i] * self.wind_quantum_mps)
            X[i + 1 : j + 1] = _propagate(d, X[i], U[i:j])
            i = j
        # outputs of samples k+1 .. k+n (each with its own wind's C, D)
        U_out = np.empty_like(U)
        U_out[:, :4] = s
        U_out[:, 4:] = rows[:, :n_q]
        Y = np.empty((n_steps, N_OUTPUTS))
        i = 0
        while i < n_steps:
            j = i + 1
            while j < n_steps and keys[j + 1] == keys[i + 1]:
                j += 1
            d = self._discrete_for(keys[i + 1] * self.wind_quantum_mps)
            Y[i:j] = X[i + 1 : j + 1] @ d.C.T + U_out[i:j] @ d.D.T
            i = j
        lim = self.divergence_limit_m
        bad = self.diverging(Y)
        n_ok = n_steps
        if np.any(bad):
            n_ok = int(np.argmax(bad))
            t_bad = times[n_ok + 1]
            self.divergence = Divergence(
                t_bad,
                self.k + n_ok + 1,
                self.wind(t_bad),
                f"response exceeded {lim:g} m (divergence/flutter)",
            )
        Y = Y[:n_ok]
        if n_ok > 0:
            self.commit_block(Y, X[n_ok], s, rows[n_ok - 1])
        return Y

    def diverging(self, Y: np.ndarray) -> np.ndarray:
        """Per row of outputs Y, whether `step` would stop there: a displacement beyond the
        divergence limit (m) or a value that is not finite (bool array)."""
        lim = self.divergence_limit_m
        bad: np.ndarray = ~(
            (np.abs(Y[:, ROW_DISP]).max(axis=1) < lim)
            & (np.abs(Y[:, ROW_Z]).max(axis=1) < lim)
            & np.all(np.isfinite(Y), axis=1)
        )
        return bad

    def wind_keys(self, times_s: np.ndarray) -> np.ndarray:
        """The quantized-wind cache key (int) of the samples at times_s (s)."""
        if self.wind.is_constant:
            return np.full(len(times_s), self._quantize(self.wind(0.0)))
        return np.array([self._quantize(self.wind(t)) for t in times_s])

    def discrete_for_key(self, key: int) -> _Discrete:
        """The cached discretization (Ad, Bd, C, D) of quantized-wind key `key`."""
        return self._discrete_for(key * self.wind_quantum_mps)

    @property
    def load_row(self) -> np.ndarray:
        """The load row (F_1..F_N, M_1..M_N, u', w') of the current sample (a view)."""
        return self._load_row

    def commit_block(
        self,
        Y: np.ndarray,
        x_last: np.ndarray,
        ram: np.ndarray,
        row_last: np.ndarray,
        ram_work_j: np.ndarray | None = None,
    ) -> None:
        """Advance n = len(Y) > 0 samples computed block-wise outside `step`.

        Y: the TRUE outputs of samples k+1..k+n (rows as in ModalModel.output_matrices);
        x_last: the state of sample k+n; ram: the ram displacements (m) in effect there;
        row_last: its load row. ram_work_j: the work of each ram step taken at samples
        k..k+n-1 (J, as `step` computes it), added to the energy and power statistics.
        Slack events are counted on Y; divergence is the caller's to have checked. With the
        sensor noise on, y_measured is left to the caller.
        """
        n = Y.shape[0]
        slack = np.abs(Y[:, ROW_DT]) >= self.t0_n
        if np.any(slack):
            times = (self.k + 1 + np.arange(n)) * self.dt_s
            for c, name in enumerate(CABLES):
                hits = np.flatnonzero(slack[:, c])
                if hits.size:
                    self.slack.count[name] += int(hits.size)
                    if self.slack.first_t_s[name] is None:
                        self.slack.first_t_s[name] = float(times[hits[0]])
        if ram_work_j is not None and ram_work_j.size:
            p = np.abs(ram_work_j) * self.rate_hz
            self.energy_j += float(ram_work_j.sum())
            self._power_sq_sum += float(np.dot(p, p))
            self.peak_power_w = max(self.peak_power_w, float(p.max()))
        nx = self._nx
        self._xu[:nx] = x_last
        self._xu[nx : nx + 4] = ram
        self._xu[nx + 4 :] = row_last[: self._nq]
        self.k += n
        self._load_row = row_last
        self._disc = self._discrete_for(self.wind(self.t_s))
        self.y = Y[-1].copy()
        self.y_list = self.y.tolist()
        if self._noise is None:
            self._measure()

    def ram_work(self, y_T: np.ndarray, ram_prev: np.ndarray, ram: np.ndarray) -> np.ndarray:
        """Work (J) of each ram step of a block: from ram_prev to ram (m, rows of 4) at
        samples whose outputs are y_T (the tension change rows used), as `step` computes
        it: -(T(S_old) + T(S_new))/2 (S_new - S_old) summed over the stays (eq 104)."""
        ds = ram - ram_prev
        t_old = self.t0_n + y_T[:, ROW_DT]
        work: np.ndarray = -np.einsum("ij,ij->i", t_old + (0.5 * self.model.k_axial) * ds, ds)
        return work


def _propagate(d: _Discrete, x0: np.ndarray, U: np.ndarray) -> np.ndarray:
    """States x_1..x_n of x_{k+1} = Ad x_k + Bd u_k via the eigenbasis and lfilter."""
    if d._eig is None:
        d._eig = eigen_system(d.Ad, d.Bd)
    return propagate_lti(d._eig, d.Ad, d.Bd, x0, U)


def eigen_system(A: np.ndarray, B: np.ndarray) -> tuple[Any, ...]:
    """(lam, V, V^-1, V^-1 B) of x' = A x + B u for `propagate_lti`; () when A's eigenvectors
    are ill-conditioned (near-defective A: plain recursion)."""
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) > 1e8:
        return ()
    Vinv = np.linalg.inv(V)
    return (lam, V, Vinv, Vinv @ B)


def propagate_lti(
    eig: tuple[Any, ...], A: np.ndarray, B: np.ndarray, x0: np.ndarray, U: np.ndarray
) -> np.ndarray:
    """States x_1..x_n of x_{k+1} = A x_k + B u_k from x_0 for inputs U (n rows), in the
    eigenbasis `eig` of `eigen_system` with scipy.signal.lfilter (exact to rounding)."""
    if not eig:  # defective: plain recursion
        out = np.empty((U.shape[0], x0.size))
        x = x0
        for i in range(U.shape[0]):
            x = A @ x + B @ U[i]
            out[i] = x
        return out
    lam, V, Vinv, VB = eig
    z0 = Vinv @ x0
    W = U @ VB.T  # (n, nx) complex forcing of each eigen-coordinate
    Z = np.empty(W.shape, dtype=complex)
    for m in range(lam.size):
        Z[:, m], _ = scipy.signal.lfilter([1.0], [1.0, -lam[m]], W[:, m], zi=[lam[m] * z0[m]])
    result: np.ndarray = (Z @ V.T).real
    return result


class _ZeroLoads:
    """No buffeting: zero loads and zero wind fluctuations."""

    def __init__(self, n: int) -> None:
        self._row = np.zeros(n)

    def take(self) -> np.ndarray:
        return self._row

    def take_many(self, n: int) -> np.ndarray:
        return np.zeros((n, self._row.size))
