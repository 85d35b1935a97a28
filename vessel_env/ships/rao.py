"""A ship in waves from response amplitude operators (RAOs): the first-order wave-frequency (WF) motion
and the second-order mean and slowly varying drift loads (Fossen 2021, §10.2.3-10.2.4; MSS's
`waveMotionRAO.m`).

A long-crested sea is a sum of N components k with frequency w_k (rad/s), amplitude a_k =
sqrt(2 S(w_k) dw) (m) and phase theta_k (rad), travelling towards the NED direction beta_wave (rad,
from North to East, as the current's beta_c). Relative to a ship at heading psi the waves come at
beta = beta_wave - psi (0 a following sea, pi a head sea, pi/2 waves travelling to starboard), met at
the encounter frequency w_e = |w - w^2 U cos(beta) / g| (U the ship's speed). A component's phase
moves at w_e; MSS writes it w_e t + phase_k, which is the same phase while U and psi stay
constant (`advance_phases` integrates it, so that a turning ship keeps a continuous sea).

WF motion, per degree of freedom d (surge, sway: m; yaw: rad), with the complex motion RAO R_d(w, beta)
(Fossen 2021, eq. 10.105):

    eta_d = sum_k |R_d| a_k cos(theta_k + angle(R_d)),   nu_d = sum_k |i w_e R_d| a_k cos(theta_k + angle(i w_e R_d))

the position and velocity the ship's motion has on top of its low-frequency (manoeuvring) motion:
what a position and heading sensor measures is their sum (Fossen 2021, §10.2.3, the principle of
superposition).

Drift, per load d (surge X, sway Y: N; yaw N: N m), with the mean drift coefficient D_d(w, beta)
(N/m^2, N m/m^2: the mean load in a regular wave of unit amplitude), by Newman's (1974)
approximation, which keeps the difference-frequency terms only (Faltinsen 1990, eq. 5.52):

    F_d = Re[(sum_k s_k a_k sqrt|D_d,k| e^{i theta_k}) conj(sum_j a_j sqrt|D_d,j| e^{i theta_j})],  s_k = sign D_d,k

whose mean over the sea is sum_k a_k^2 D_d,k (the mean drift) and which varies at the wave groups'
difference frequencies, slowly against the WF motion.

The tables: zero-speed RAOs and drift coefficients of MSS's S175 container ship (ShipX:
HYDRO/vessels_shipx/s175/s175.mat; L 175 m, B 25.4 m, T 9.5 m, the hull of `container.m`) and its
WAMIT tanker (HYDRO/vessels_wamit/tanker/tanker.mat; L 246 m, B 46 m, T 10 m), in
`vessel_env/ships/data` (exported by tests/data/mss/waves/make_rao_refs.m). Interpolation is linear in
frequency (extrapolated past the table's ends, as MSS's interp1 'linear', 'extrap') and in heading,
periodic over the circle (MSS extrapolates past its last heading of 350 deg instead: the two differ
for beta in (350, 360) deg only). The drift tables are read over 0-180 deg and mirrored: a ship is
symmetric port to starboard, so surge's coefficient at -beta is its value at beta and sway's and
yaw's are the negatives. (MSS's mirrored halves keep yaw's sign in s175.mat, and take the
tanker's from the unflipped order in tanker.mat.)

A ship without a table of its own takes the nearest hull's, Froude-scaled to its length L by
lambda = L / L_table (Fossen 2021, §10.2; ITTC): frequencies by 1 / sqrt(lambda), rotations per metre
of wave amplitude by 1 / lambda, translations unchanged, drift forces per square metre of amplitude
by lambda and drift moments by lambda^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor

DATA = Path(__file__).parent / "data"
DOFS = ("surge", "sway", "yaw")  # the horizontal-plane degrees of freedom the tables hold, in this order


@dataclass(frozen=True)
class RAOTable:
    """One hull's zero-speed motion RAOs and mean drift coefficients (float64 numpy arrays)."""

    name: str
    length: float  # m, L_pp
    beam: float  # m
    draft: float  # m
    g: float  # m/s^2, the table's
    headings: np.ndarray  # (H,) rad, 0 .. 2 pi - dh, beta = beta_wave - psi
    motion_w: np.ndarray  # (W,) rad/s
    motion: np.ndarray  # (3, W, H) complex: surge, sway (m/m), yaw (rad/m)
    drift_w: np.ndarray  # (Wd,) rad/s
    drift: np.ndarray  # (3, Wd, H): surge, sway (N/m^2), yaw (N m/m^2), mirrored from 0..pi

    def scaled(self, length: float, name: str | None = None) -> RAOTable:
        """Froude-scaled to a hull of length `length` (m)."""
        lam = length / self.length
        rotation = np.array([1.0, 1.0, 1.0 / lam])[:, None, None]
        moment = np.array([lam, lam, lam**2])[:, None, None]
        return RAOTable(
            name or f"{self.name} scaled to {length:g} m",
            length,
            self.beam * lam,
            self.draft * lam,
            self.g,
            self.headings,
            self.motion_w / math.sqrt(lam),
            self.motion * rotation,
            self.drift_w / math.sqrt(lam),
            self.drift * moment,
        )


def _mirrored(half: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """(3, W, H) drift over the whole circle from its values over 0..pi: surge's even, sway's and yaw's odd."""
    out = np.empty_like(half)
    sign = np.array([1.0, -1.0, -1.0])[:, None]
    for j, beta in enumerate(headings):
        mirror = 2 * math.pi - beta
        if beta <= math.pi + 1e-9:
            out[:, :, j] = half[:, :, j]
        else:
            i = int(np.argmin(np.abs(headings - mirror)))
            out[:, :, j] = sign * half[:, :, i]
    return out


def table_from_octave(text: str | Path, out: str | Path) -> None:
    """Store a table written by tests/data/mss/waves/make_rao_refs.m (`<name>_rao.txt`: one table per line,
    Octave's column order) as `out` (.npz), the form `load_table` reads."""
    rows = {}
    for line in Path(text).read_text().splitlines():
        key, *values = line.split()
        rows[key] = np.array([float(v) for v in values])
    H = len(rows["headings"])
    data = {k: rows[k] for k in ("main", "headings", "motion_w", "drift_w")}
    for dof in DOFS:
        for key, w in (
            (f"motion_amp_{dof}", "motion_w"),
            (f"motion_phase_{dof}", "motion_w"),
            (f"drift_{dof}", "drift_w"),
        ):
            data[key] = rows[key].reshape(H, len(rows[w])).T  # (W, H)
    np.savez_compressed(out, **data)


@cache
def load_table(name: str) -> RAOTable:
    """A stored hull's table: "s175" (MSS's S175 container ship) or "wamit_tanker" (its WAMIT tanker)."""
    path = DATA / f"{name}_rao.npz"
    if not path.is_file():
        raise ValueError(f"no RAO table {name!r}; stored: {sorted(p.name[:-8] for p in DATA.glob('*_rao.npz'))}")
    d = np.load(path)
    length, beam, draft, g, _rho = (float(x) for x in d["main"])
    headings = d["headings"]
    motion = np.stack([d[f"motion_amp_{k}"] * np.exp(1j * d[f"motion_phase_{k}"]) for k in DOFS])
    drift = _mirrored(np.stack([d[f"drift_{k}"] for k in DOFS]), headings)
    return RAOTable(name, length, beam, draft, g, headings, d["motion_w"], motion, d["drift_w"], drift)


# each vessel's table: its own hull's, or the nearest one Froude-scaled to its length
VESSEL_TABLES = {"mariner": ("s175", 160.93), "container": ("s175", None), "tanker": ("wamit_tanker", 304.8)}


def vessel_table(vessel: str) -> RAOTable:
    """The RAO table of a project vessel (VESSEL_TABLES)."""
    if vessel not in VESSEL_TABLES:
        raise ValueError(f"no RAO table for vessel {vessel!r}; one of {sorted(VESSEL_TABLES)}")
    name, length = VESSEL_TABLES[vessel]
    table = load_table(name)
    return table if length is None else table.scaled(length, f"{name} scaled to {vessel} ({length:g} m)")


def _interp_frequency(w: np.ndarray, values: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """values (..., W, H) at the frequencies omega (N,): (..., N, H), linear, extrapolated at both ends."""
    i = np.clip(np.searchsorted(w, omega) - 1, 0, len(w) - 2)
    t = (omega - w[i]) / (w[i + 1] - w[i])
    return values[..., i, :] * (1 - t)[:, None] + values[..., i + 1, :] * t[:, None]


class SeaTables(NamedTuple):
    """A table read at a sea's component frequencies, as tensors for the batched env (and a compiled
    step's inputs): the headings' spacing (rad) and, over the headings with the first repeated at 2 pi
    so that heading interpolation is periodic, the motion RAOs' real and imaginary parts and the drift
    coefficients, each (H + 1, 3, N): heading-major, so that reading a ship's heading gathers contiguous
    rows (heading-last gathers ran ~4x slower compiled at 16k ships). The table's headings are equally
    spaced from 0."""

    dh: Tensor  # () rad
    motion_re: Tensor  # (H + 1, 3, N)
    motion_im: Tensor  # (H + 1, 3, N)
    drift: Tensor  # (H + 1, 3, N)

    @classmethod
    def at(cls, table: RAOTable, omega: Tensor) -> SeaTables:
        w = omega.detach().cpu().double().numpy()
        steps = np.diff(np.append(table.headings, 2 * math.pi))
        if table.headings[0] != 0 or not np.allclose(steps, steps[0]):
            raise ValueError(f"RAO table {table.name!r}: headings must be equally spaced from 0")
        motion = _interp_frequency(table.motion_w, table.motion, w)
        drift = _interp_frequency(table.drift_w, table.drift, w)

        def wrap(x: np.ndarray) -> Tensor:  # (3, N, H) -> (H + 1, 3, N)
            rows = np.moveaxis(np.concatenate([x, x[..., :1]], -1), -1, 0)
            return torch.as_tensor(np.ascontiguousarray(rows), dtype=omega.dtype, device=omega.device)

        dh = torch.tensor(float(steps[0]), dtype=omega.dtype, device=omega.device)
        return cls(dh, wrap(motion.real), wrap(motion.imag), wrap(drift))

    def _at(self, values: Tensor, beta: Tensor) -> Tensor:
        """values (H + 1, 3, N) at the relative wave directions beta (B,): (3, B, N), linear in heading over
        the circle."""
        x = torch.remainder(beta, 2 * math.pi) / self.dh
        i = x.floor().clamp(0, values.shape[0] - 2)
        t = (x - i)[:, None, None]
        i = i.long()
        return (values[i] * (1 - t) + values[i + 1] * t).permute(1, 0, 2)

    def motion_parts_at(self, beta: Tensor) -> tuple[Tensor, Tensor]:
        """The motion RAOs' real and imaginary parts (3, B, N) at the relative wave directions beta (B,)."""
        return self._at(self.motion_re, beta), self._at(self.motion_im, beta)

    def motion_at(self, beta: Tensor) -> Tensor:
        """The complex motion RAOs (3, B, N) at the relative wave directions beta (B,)."""
        return torch.complex(*self.motion_parts_at(beta))

    def drift_at(self, beta: Tensor) -> Tensor:
        """The mean drift coefficients (3, B, N) at the relative wave directions beta (B,)."""
        return self._at(self.drift, beta)


def encounter_frequency(omega: Tensor, U: Tensor, beta: Tensor, g: float) -> Tensor:
    """|w - w^2 U cos(beta) / g| (B, N) for the components' frequencies omega (N,), speeds U and relative
    wave directions beta (B,)."""
    return torch.abs(omega - omega**2 / g * U[:, None] * torch.cos(beta)[:, None])


def advance_phases(theta: Tensor, omega_e: Tensor, dt: float) -> Tensor:
    """The components' phases (B, N) after dt seconds at the encounter frequencies omega_e (B, N)."""
    return torch.remainder(theta + omega_e * dt, 2 * math.pi)


def wave_frequency_motion_parts(
    rao_re: Tensor, rao_im: Tensor, amplitude: Tensor, theta: Tensor, omega_e: Tensor
) -> tuple[Tensor, Tensor]:
    """`wave_frequency_motion` from the RAOs' real and imaginary parts (3, B, N), in real arithmetic (a
    compiled step's form): Re[R a e^{i theta}] = a (Re R cos theta - Im R sin theta), and the velocity
    Re[i w_e R a e^{i theta}] = -w_e a (Re R sin theta + Im R cos theta)."""
    c, s = amplitude * torch.cos(theta), amplitude * torch.sin(theta)  # (B, N)
    eta = (rao_re * c - rao_im * s).sum(-1)
    nu = -(omega_e * (rao_re * s + rao_im * c)).sum(-1)
    return eta, nu


def wave_frequency_motion(rao: Tensor, amplitude: Tensor, theta: Tensor, omega_e: Tensor) -> tuple[Tensor, Tensor]:
    """The WF position and velocity (3, B) in surge, sway (m, m/s) and yaw (rad, rad/s) from the complex
    RAOs (3, B, N), the amplitudes (N,) or (B, N), the phases (B, N) and the encounter frequencies (B, N)."""
    return wave_frequency_motion_parts(rao.real, rao.imag, amplitude, theta, omega_e)


def drift_loads(drift: Tensor, amplitude: Tensor, theta: Tensor) -> Tensor:
    """The mean and slowly varying drift loads (3, B): surge X, sway Y (N), yaw N (N m), by Newman's
    approximation from the drift coefficients (3, B, N), the amplitudes (N,) or (B, N) and the phases (B, N):
    Re[S conj(P)] with S = sum_k s_k r_k a_k e^{i theta_k} and P = sum_k r_k a_k e^{i theta_k}, r_k =
    sqrt|D_k|, in real arithmetic."""
    root = torch.sqrt(drift.abs())
    c, s = amplitude * torch.cos(theta), amplitude * torch.sin(theta)
    signed = torch.sign(drift) * root
    return (signed * c).sum(-1) * (root * c).sum(-1) + (signed * s).sum(-1) * (root * s).sum(-1)


def wave_elevation(amplitude: Tensor, theta: Tensor) -> Tensor:
    """The sea's elevation at the ship (B,), m: sum_k a_k cos(theta_k)."""
    return (amplitude * torch.cos(theta)).sum(-1)
