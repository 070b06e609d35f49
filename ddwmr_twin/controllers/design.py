"""Gains of the cascaded controller, designed for the rate it runs at (sampled, zero-order hold).

The controller updates every T = 1/rate_hz and holds its output in between, so both loops are
designed on their zero-order-hold discretisations (python-control ``c2d``), with the paper's
continuous closed-loop poles s mapped to z = e^{sT}:

- **outer loop**: each axis' double integrator of eq. (9), ZOH-sampled:
  Φ = [[1, T], [0, 1]], Γ = [[T²/2], [T]]; K_FL of eq. (15) by placement of e^{sT};
- **inner loop**: the augmented system of eq. (21) in the form the controller runs,
  state [ξ; x] with the integrated tracking error ξ[k+1] = ξ[k] + T (r[k] − C x[k]) and the
  ZOH-sampled motor + chassis model x[k+1] = A_d x[k] + B_d u[k]:

      [ξ; x][k+1] = [[I, −T C], [0, A_d]] [ξ; x][k] + [[0], [B_d]] u[k],
      u[k] = −K1 ξ[k] − K2 x[k]                                      (eq. 23, sampled)

  [K1 K2] by placement of e^{sT} (``place``) or by ``dlqr`` with the same weights
  (``lqr``; a common positive scale of Q and R leaves the gain unchanged, so the
  continuous weights carry over).

As T → 0 the gains tend to the continuous design of the paper; at the default 500 Hz they
differ from it by up to 19 % (the sampled loop needs less gain for the same poles).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ddwmr_twin.controllers.config import ControllerConfig, check_rate
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import RobotParams

__all__ = ["place", "discrete_double_integrator", "outer_gains", "InnerDesign",
           "inner_design"]


def place(a: np.ndarray, b: np.ndarray, poles: tuple[complex, ...] | list[complex]) -> np.ndarray:
    """State-feedback gain K with eig(a − b K) = ``poles`` (continuous s or discrete z alike).

    python-control: ``acker`` for one input (it also takes repeated poles), else ``place``;
    place's occasional 'Convergence was not reached' warning is replaced by a check of the
    closed-loop eigenvalues (the poles are then placed exactly all the same).

    Raises:
        ParameterError: the poles cannot be placed (e.g. a pole repeated more often than
            there are inputs).
    """
    import control  # lazy: python-control (and matplotlib) when a design runs

    try:
        if b.shape[1] == 1:
            k = np.asarray(control.acker(a, b, list(poles)), dtype=float).reshape(1, -1)
        else:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*Convergence was not reached.*")
                k = np.asarray(control.place(a, b, list(poles)), dtype=float)
    except ValueError as exc:
        raise ParameterError(f"pole placement failed for {list(poles)}: "
                             f"{' '.join(str(exc).split())}") from None
    got = np.sort_complex(np.linalg.eigvals(a - b @ k))
    want = np.sort_complex(np.asarray(poles, dtype=complex))
    if not np.allclose(got, want, rtol=1e-6, atol=1e-6 * max(1.0, np.abs(want).max())):
        raise ParameterError(f"pole placement failed: asked {np.round(want, 6).tolist()}, "
                             f"got {np.round(got, 6).tolist()}")
    return k


def discrete_double_integrator(period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Γ) of ẍ = u sampled with a zero-order hold at ``period_s`` [s] (python-control
    ``c2d``)."""
    import control  # lazy: python-control (and matplotlib) when a design runs

    sys = control.c2d(control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], 0.0),
                      period_s, method="zoh")
    return np.asarray(sys.A, dtype=float), np.asarray(sys.B, dtype=float)


def outer_gains(config: ControllerConfig) -> np.ndarray:
    """K_FL of eq. (15), shape (2, 4) on z = [X, Ẋ, Y, Ẏ], for ``config``'s outer poles
    [rad/s] mapped to e^{sT}."""
    ts = config.period_s
    poles = config.outer_poles
    px, py = (poles, poles) if len(poles) == 2 else (poles[:2], poles[2:])
    phi, gam = discrete_double_integrator(ts)
    kx = place(phi, gam, [math.exp(p * ts) for p in px]).ravel()
    ky = place(phi, gam, [math.exp(p * ts) for p in py]).ravel()
    return np.array([[kx[0], kx[1], 0.0, 0.0], [0.0, 0.0, ky[0], ky[1]]])


@dataclass(frozen=True)
class InnerDesign:
    """The sampled inner loop's design.

    Attributes:
        k1: gain on the integrated tracking error ξ [m, rad], shape (2, 2) [V/m, V/rad].
        k2: gain on x = [i_R, ω_R, i_L, ω_L] (motor speeds), shape (2, 4) [V/A, V·s/rad].
        phi, gamma: the discrete augmented system (6×6, 6×2) it was placed on.
        poles_z: closed-loop eigenvalues of Φ − Γ K, shape (6,) (complex).
        poles_s: their continuous equivalents ln(z)/T [rad/s], shape (6,) (complex).
        dominant_pole_rad_s: real part of the slowest of ``poles_s`` [rad/s].
    """

    k1: np.ndarray
    k2: np.ndarray
    phi: np.ndarray
    gamma: np.ndarray
    poles_z: np.ndarray
    poles_s: np.ndarray
    dominant_pole_rad_s: float


def _augmented_continuous(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """A_a of eq. (21) on [ξ; x] (6×6)."""
    aa = np.zeros((6, 6))
    aa[:2, 2:] = -c
    aa[2:, 2:] = a
    return aa


def _b_aug(b: np.ndarray) -> np.ndarray:
    """B_a of eq. (21) (6×2)."""
    ba = np.zeros((6, 2))
    ba[2:] = b
    return ba


_DESIGNS: dict[tuple[str, str], InnerDesign] = {}
"""inner_design's results by the exact text (``repr``) of its arguments."""

_DESIGNS_KEPT = 256
"""Designs kept in :data:`_DESIGNS` (all dropped when it is full)."""


def inner_design(config: ControllerConfig, params: RobotParams) -> InnerDesign:
    """[K1 K2] of the sampled eq. (21)–(23) for the design model ``params``.

    A design is computed once per process for the same ``config`` and ``params`` (keyed by
    their ``repr``, exact to the last bit of every float) and shared: a study's or a tuner's
    runs all design on the same nominal model (a design ~0.1 CPU-s at load 12, a third of the
    30 s circle's ``run``). Its arrays are read-only.

    Raises:
        ParameterError: the poles cannot be placed, or (``lqr``) the continuous LQR design's
            fastest closed-loop pole is too fast for ``config.rate_hz``
            (:func:`~ddwmr_twin.controllers.config.check_rate`; for ``place`` the settings
            check it themselves).
    """
    key = (repr(config), repr(params))
    design = _DESIGNS.get(key)
    if design is None:
        design = _inner_design(config, params)
        for v in (design.k1, design.k2, design.phi, design.gamma, design.poles_z,
                  design.poles_s):
            v.setflags(write=False)
        if len(_DESIGNS) >= _DESIGNS_KEPT:
            _DESIGNS.clear()
        _DESIGNS[key] = design
    return design


def _inner_design(config: ControllerConfig, params: RobotParams) -> InnerDesign:
    import control  # lazy: python-control (and matplotlib) when a design runs

    ts = config.period_s
    a, b, c = state_matrices(params)
    sysd = control.c2d(control.ss(a, b, c, np.zeros((2, 2))), ts, method="zoh")
    ad, bd = np.asarray(sysd.A, dtype=float), np.asarray(sysd.B, dtype=float)
    phi = np.zeros((6, 6))
    phi[:2, :2] = np.eye(2)
    phi[:2, 2:] = -ts * c
    phi[2:, 2:] = ad
    gam = np.zeros((6, 2))
    gam[2:] = bd
    if config.inner_design == "place":
        k = place(phi, gam, [math.exp(p * ts) for p in config.inner_poles])
    else:
        q, r = np.diag(config.lqr_q), config.lqr_r * np.eye(2)
        # the weights' continuous-time poles are "the chosen poles" the rate must carry
        _, _, cont = control.lqr(_augmented_continuous(a, b, c), _b_aug(b), q, r)
        check_rate(config.rate_hz, tuple(complex(v) for v in cont),
                   what="LQR closed-loop poles")
        k, _, _ = control.dlqr(phi, gam, q, r)
        k = np.asarray(k, dtype=float)
    z = np.linalg.eigvals(phi - gam @ k)
    if np.any(np.abs(z) >= 1.0):
        raise ParameterError(f"the sampled inner loop is unstable at rate_hz = "
                             f"{config.rate_hz:g} (closed-loop |z| up to {np.abs(z).max():.3f})")
    s = np.log(z.astype(complex)) / ts
    return InnerDesign(k1=k[:, :2].copy(), k2=k[:, 2:].copy(), phi=phi, gamma=gam,
                       poles_z=z, poles_s=s, dominant_pole_rad_s=float(s.real.max()))
