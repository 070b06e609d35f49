"""The deployable controller as one C header: ``tune --export gains.h``.

The header holds the constants of :func:`~ddwmr_twin.controllers.deploy.deployment` and the
controller itself as ``static`` C functions (C99, ``<math.h>`` only, no allocation): the
paper's outer loop (feedback linearisation with the dynamic extension, the regularised
division, the yaw-rate bound, the turn-on-the-spot and wait branches, holding a resting
reference, the drive limits on ν̇ and ω̇, the speed bound) and its inner loop (state feedback
with integral action, the latency predictor, the supply clip and the anti-windup), or
Kanayama's law over the same inner loop. Each line repeats the Python controller's
arithmetic in the same order, so with the same libm a compiler that neither contracts nor
reorders floating point (``-ffp-contract=off``, no ``-ffast-math``) gives the Python
controller's voltages (``tests/test_gains_export.py`` compiles it with the system C compiler
and compares a recorded sequence of readings to 1e-12 V).

Usage::

    #include "gains.h"
    ddwmr_state_t s;  ddwmr_reset(&s);
    every period T = DDWMR_PERIOD_S:
        ddwmr_reference_t r = {x, y, dx, dy, ddx, ddy};     // the reference at t [SI]
        ddwmr_reading_t m = {x, y, theta, w_r, w_l, i_r, i_l};  // the sensors [SI]
        double u_r, u_l;  ddwmr_update(&s, &r, &m, &u_r, &u_l);  // terminal voltages [V]
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

from ddwmr_twin.io.outputs import atomic_write_text

__all__ = ["gains_header", "write_gains_header"]

_VF = {"model": 0, "measured": 1, "command": 2}


def _num(v: float) -> str:
    """A double as a C literal that reads back to the same double."""
    v = float(v)
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    text = repr(v)
    return text if ("." in text or "e" in text or "n" in text) else text + ".0"


def _array(name: str, rows: Sequence[Any], comment: str) -> str:
    if rows and isinstance(rows[0], (list, tuple)):
        body = ",\n    ".join("{" + ", ".join(_num(v) for v in row) + "}" for row in rows)
        dims = f"[{len(rows)}][{len(rows[0])}]"
    else:
        body = ", ".join(_num(v) for v in rows)
        dims = f"[{len(rows)}]"
    return (f"/* {comment} */\nstatic const double {name}{dims} DDWMR_UNUSED = {{\n    "
            f"{body}}};\n")


_TYPES = """
typedef struct {          /* the reference at the period's start [m, m/s, m/s^2] */
    double x, y, dx, dy, ddx, ddy;
} ddwmr_reference_t;

typedef struct {          /* what the sensors read [m, m, rad (unwrapped), rad/s, rad/s, A, A] */
    double x_m, y_m, theta_rad, wheel_speed_right_rad_s, wheel_speed_left_rad_s,
        current_right_a, current_left_a;
} ddwmr_reading_t;
"""

_INNER = r"""
/* The inner loop (eq. 21-23, sampled): voltages for (nu_ref, omega_ref) [V]. */
static inline void ddwmr__inner(ddwmr_state_t *s, double nu_ref, double omega_ref,
                         const ddwmr_reading_t *m, double *u_right, double *u_left) {
    const double wr = m->wheel_speed_right_rad_s * DDWMR_GEAR_RATIO[0];
    const double wl = m->wheel_speed_left_rad_s * DDWMR_GEAR_RATIO[1];
    const double e_nu = nu_ref - (DDWMR_C[0][1] * wr + DDWMR_C[0][3] * wl);
    const double e_om = omega_ref - (DDWMR_C[1][1] * wr + DDWMR_C[1][3] * wl);
    const double xi0 = s->xi[0], xi1 = s->xi[1];
    const double lim = DDWMR_SUPPLY_V;
    double ux2 = DDWMR_K2_FED[0][0] * m->current_right_a + DDWMR_K2_FED[0][1] * wr
        + DDWMR_K2_FED[0][2] * m->current_left_a + DDWMR_K2_FED[0][3] * wl;
    double uy2 = DDWMR_K2_FED[1][0] * m->current_right_a + DDWMR_K2_FED[1][1] * wr
        + DDWMR_K2_FED[1][2] * m->current_left_a + DDWMR_K2_FED[1][3] * wl;
    double u_r, u_l;
    int j;
#if DDWMR_LATENCY_PERIODS > 0
    ux2 += DDWMR_H_REF[0][0] * nu_ref + DDWMR_H_REF[0][1] * omega_ref;
    uy2 += DDWMR_H_REF[1][0] * nu_ref + DDWMR_H_REF[1][1] * omega_ref;
    for (j = 0; j < DDWMR_LATENCY_PERIODS; ++j) {
        ux2 += DDWMR_G_SENT[j][0][0] * s->sent[j][0] + DDWMR_G_SENT[j][0][1] * s->sent[j][1];
        uy2 += DDWMR_G_SENT[j][1][0] * s->sent[j][0] + DDWMR_G_SENT[j][1][1] * s->sent[j][1];
    }
#endif
    u_r = -(DDWMR_K1[0][0] * xi0 + DDWMR_K1[0][1] * xi1) - ux2;
    u_l = -(DDWMR_K1[1][0] * xi0 + DDWMR_K1[1][1] * xi1) - uy2;
    if (-lim <= u_r && u_r <= lim && -lim <= u_l && u_l <= lim) {
        s->saturated = 0;
        s->xi[0] = xi0 + DDWMR_PERIOD_S * e_nu;
        s->xi[1] = xi1 + DDWMR_PERIOD_S * e_om;
    } else {    /* anti-windup: the integrator where it reproduces the clipped voltage */
        double vr, vl;
        s->saturated = 1;
        u_r = u_r < -lim ? -lim : (u_r > lim ? lim : u_r);
        u_l = u_l < -lim ? -lim : (u_l > lim ? lim : u_l);
        vr = -(u_r + ux2);
        vl = -(u_l + uy2);
        s->xi[0] = DDWMR_K1_INV[0][0] * vr + DDWMR_K1_INV[0][1] * vl;
        s->xi[1] = DDWMR_K1_INV[1][0] * vr + DDWMR_K1_INV[1][1] * vl;
    }
#if DDWMR_LATENCY_PERIODS > 0
    for (j = 0; j + 1 < DDWMR_LATENCY_PERIODS; ++j) {
        s->sent[j][0] = s->sent[j + 1][0];
        s->sent[j][1] = s->sent[j + 1][1];
    }
    s->sent[DDWMR_LATENCY_PERIODS - 1][0] = u_r;
    s->sent[DDWMR_LATENCY_PERIODS - 1][1] = u_l;
#endif
    (void)j;
    *u_right = u_r;
    *u_left = u_l;
}
"""

_PAPER = r"""
typedef struct {
    double nu, nu_model, omega;   /* dynamic extension, model speed, yaw-rate reference */
    int holding, has_heading;     /* holding a resting reference; its last heading known */
    double heading;               /* the reference's last heading [rad] */
    double xi[2];                 /* inner integrator */
    double sent[DDWMR_SENT_SIZE][2];   /* the last commands (latency predictor) */
    int saturated;
    double nu_ref, omega_ref;     /* the last inner references [m/s, rad/s] */
} ddwmr_state_t;

static inline void ddwmr_reset(ddwmr_state_t *s) {     /* the robot at rest */
    int j;
    s->nu = 0.0; s->nu_model = 0.0; s->omega = 0.0;
    s->holding = 0; s->has_heading = 0; s->heading = 0.0;
    s->xi[0] = 0.0; s->xi[1] = 0.0; s->saturated = 0;
    s->nu_ref = 0.0; s->omega_ref = 0.0;
    for (j = 0; j < DDWMR_SENT_SIZE; ++j) { s->sent[j][0] = 0.0; s->sent[j][1] = 0.0; }
}

static inline double ddwmr__tighten(double lam, double slope, double room) {
    double q;
    if (slope <= 0.0) return lam;
    if (room <= 0.0) return 0.0;
    q = room / slope;
    return q < lam ? q : lam;
}

/* The largest lambda in [0, 1] with (a0 + lambda a, alpha0 + lambda alpha) within the
   drive limits at commanded (nu, omega). */
static inline double ddwmr__scale(double a, double alpha, double nu, double omega, double a0,
                           double alpha0) {
    double lam = 1.0, lat;
    int k;
    lam = ddwmr__tighten(lam, a, DDWMR_A_HI - a0);
    lam = ddwmr__tighten(lam, -a, a0 - DDWMR_A_LO);
    lam = ddwmr__tighten(lam, alpha, DDWMR_AL_MAX - alpha0);
    lam = ddwmr__tighten(lam, -alpha, DDWMR_AL_MAX + alpha0);
    lat = 0.5 * fabs(DDWMR_MASS * nu * omega);
    for (k = 0; k < 2; ++k) {
        const double sigma = DDWMR_SIDES[k][0], ga = DDWMR_SIDES[k][1];
        const double gal = DDWMR_SIDES[k][2], gv = DDWMR_SIDES[k][3];
        const double f = DDWMR_HM * a + sigma * DDWMR_HJ * alpha;
        const double f0 = DDWMR_HM * a0 + sigma * DDWMR_HJ * alpha0;
        const double room = DDWMR_N0[k] + DDWMR_N1 * a0 - lat;
        const double u0 = gv * (nu + sigma * DDWMR_HALF_TRACK * omega) + ga * a0 + gal * alpha0;
        const double du = ga * a + gal * alpha;
        lam = ddwmr__tighten(lam, f - DDWMR_N1 * a, room - f0);
        lam = ddwmr__tighten(lam, -f - DDWMR_N1 * a, room + f0);
        lam = ddwmr__tighten(lam, du, DDWMR_U_MAX - u0);
        lam = ddwmr__tighten(lam, -du, DDWMR_U_MAX + u0);
    }
    return lam > 0.0 ? lam : 0.0;
}

/* (a, alpha) brought within the limits: the forward acceleration first. */
static inline void ddwmr__bound(double *a, double *alpha, double nu, double omega) {
    double aa = *a, al = *alpha;
    if (DDWMR_A_LO < aa && aa < DDWMR_A_HI && -DDWMR_AL_MAX < al && al < DDWMR_AL_MAX) {
        const double room = DDWMR_N1 * aa - 0.5 * fabs(DDWMR_MASS * nu * omega);
        const double wo = DDWMR_HALF_TRACK * omega;
        const double fr = DDWMR_HM * aa + DDWMR_HJ * al;
        const double fl = DDWMR_HM * aa - DDWMR_HJ * al;
        const double ur = DDWMR_SIDES[0][3] * (nu + wo) + DDWMR_SIDES[0][1] * aa
            + DDWMR_SIDES[0][2] * al;
        const double ul = DDWMR_SIDES[1][3] * (nu - wo) + DDWMR_SIDES[1][1] * aa
            + DDWMR_SIDES[1][2] * al;
        if (fabs(fr) < DDWMR_N0[0] + room && fabs(fl) < DDWMR_N0[1] + room
            && -DDWMR_U_MAX < ur && ur < DDWMR_U_MAX && -DDWMR_U_MAX < ul
            && ul < DDWMR_U_MAX)
            return;
    }
    aa = ddwmr__scale(aa, 0.0, nu, omega, 0.0, 0.0) * aa;
    *a = aa;
    *alpha = ddwmr__scale(0.0, al, nu, omega, aa, 0.0) * al;
}

/* One control period: terminal voltages (right, left) [V] from the reference at the
   period's start and the sensors' reading. */
static inline void ddwmr_update(ddwmr_state_t *s, const ddwmr_reference_t *r,
                         const ddwmr_reading_t *m, double *u_right_v, double *u_left_v) {
    const double x = m->x_m, y = m->y_m, theta = m->theta_rad;
    const double ts = DDWMR_PERIOD_S, wmax = DDWMR_OMEGA_MAX;
    const double nu = s->nu;
    double vfb, c, sn, ex, ey, ux, uy, a_along, a_normal, d2, a_des, w_des, omega, al_des;
    double nxt;
    int moving;
#if DDWMR_VELOCITY_FEEDBACK == 0
    vfb = s->nu_model;
    s->nu_model = vfb + (nu - vfb) * DDWMR_MODEL_ALPHA;
#elif DDWMR_VELOCITY_FEEDBACK == 1
    vfb = DDWMR_C[0][1] * m->wheel_speed_right_rad_s * DDWMR_GEAR_RATIO[0]
        + DDWMR_C[0][3] * m->wheel_speed_left_rad_s * DDWMR_GEAR_RATIO[1];
#else
    vfb = nu;
#endif
    c = cos(theta);
    sn = sin(theta);
    ex = r->x - x;
    ey = r->y - y;
    ux = DDWMR_K_FL[0][0] * ex + DDWMR_K_FL[0][1] * (r->dx - vfb * c) + r->ddx;
    uy = DDWMR_K_FL[1][2] * ey + DDWMR_K_FL[1][3] * (r->dy - vfb * sn) + r->ddy;
    a_along = c * ux + sn * uy;
    a_normal = -sn * ux + c * uy;
    moving = r->dx * r->dx + r->dy * r->dy >= DDWMR_REST2;
    if (moving) {
        s->heading = atan2(r->dy, r->dx);
        s->has_heading = 1;
    }
    d2 = pow(ex, 2.0) + pow(ey, 2.0);
    s->holding = !moving && d2 < (s->holding ? DDWMR_LEAVE2 : DDWMR_STOP2);
    if (s->holding) {     /* reference at rest and reached: come to rest, align */
        const double err = s->has_heading ? remainder(s->heading - theta, 2.0 * M_PI) : 0.0;
        a_des = -nu / ts;
        w_des = DDWMR_K_ALIGN * err;
    } else if (!DDWMR_ALLOW_REVERSE && nu <= 0.0 && a_along < 0.0) {
        a_des = -nu / ts;
        if (moving && c * r->dx + sn * r->dy > 0.0
            && (x - r->x) * r->dx + (y - r->y) * r->dy > 0.0)
            w_des = 0.0;                          /* the reference comes: wait */
        else
            w_des = a_normal >= 0.0 ? wmax : -wmax;   /* turn on the spot */
    } else {
        const double nmin = DDWMR_NU_MIN;
        const double den = fabs(nu) >= nmin ? nu : (nu >= 0.0 ? nmin : -nmin);
        w_des = a_normal / den;
        a_des = a_along;
    }
    w_des = w_des > wmax ? wmax : (w_des < -wmax ? -wmax : w_des);
    omega = s->omega;
    al_des = (w_des - omega) / ts;
    ddwmr__bound(&a_des, &al_des, nu, omega);
    omega += al_des * ts;
    s->omega = omega;
    nxt = nu + a_des * ts;
    s->nu = nxt > DDWMR_SPEED_MAX ? DDWMR_SPEED_MAX : (nxt < DDWMR_SPEED_MIN ? DDWMR_SPEED_MIN
                                                       : nxt);
    s->nu_ref = nu;
    s->omega_ref = omega;
    ddwmr__inner(s, nu, omega, m, u_right_v, u_left_v);
}
"""

_KANAYAMA = r"""
typedef struct {
    double nu;                    /* the last speed command [m/s] */
    int has_heading;
    double theta_r;               /* the reference's last heading [rad] */
    double xi[2];
    double sent[DDWMR_SENT_SIZE][2];
    int saturated;
    double nu_ref, omega_ref;
} ddwmr_state_t;

static inline void ddwmr_reset(ddwmr_state_t *s) {
    int j;
    s->nu = 0.0; s->has_heading = 0; s->theta_r = 0.0;
    s->xi[0] = 0.0; s->xi[1] = 0.0; s->saturated = 0;
    s->nu_ref = 0.0; s->omega_ref = 0.0;
    for (j = 0; j < DDWMR_SENT_SIZE; ++j) { s->sent[j][0] = 0.0; s->sent[j][1] = 0.0; }
}

static inline void ddwmr_update(ddwmr_state_t *s, const ddwmr_reference_t *r,
                         const ddwmr_reading_t *m, double *u_right_v, double *u_left_v) {
    const double th = m->theta_rad;
    double v_r = hypot(r->dx, r->dy), w_r, th_r, c, sn, dx, dy, e_x, e_y, e_th, v, w, lo, hi;
    if (v_r > DDWMR_AT_REST) {
        th_r = atan2(r->dy, r->dx);
        w_r = (r->dx * r->ddy - r->dy * r->ddx) / (v_r * v_r);
        s->theta_r = th_r;
        s->has_heading = 1;
    } else {
        v_r = 0.0;
        w_r = 0.0;
        th_r = s->has_heading ? s->theta_r : th;
    }
    c = cos(th);
    sn = sin(th);
    dx = r->x - m->x_m;
    dy = r->y - m->y_m;
    e_x = c * dx + sn * dy;
    e_y = -sn * dx + c * dy;
    e_th = th_r - th;
    v = v_r * cos(e_th) + DDWMR_K_X * e_x;
    w = w_r + v_r * (DDWMR_K_Y * e_y + DDWMR_K_THETA * sin(e_th));
    lo = v;                                    /* max(v, nu - dv, vmin) */
    if (s->nu - DDWMR_DV > lo) lo = s->nu - DDWMR_DV;
    if (DDWMR_SPEED_MIN > lo) lo = DDWMR_SPEED_MIN;
    hi = lo;                                   /* min(lo, nu + dv, vmax) */
    if (s->nu + DDWMR_DV < hi) hi = s->nu + DDWMR_DV;
    if (DDWMR_SPEED_MAX < hi) hi = DDWMR_SPEED_MAX;
    v = hi;
    if (-DDWMR_OMEGA_MAX > w) w = -DDWMR_OMEGA_MAX;      /* min(max(w, -wmax), wmax) */
    if (DDWMR_OMEGA_MAX < w) w = DDWMR_OMEGA_MAX;
    s->nu = v;
    s->nu_ref = v;
    s->omega_ref = w;
    ddwmr__inner(s, v, w, m, u_right_v, u_left_v);
}
"""


def _define(name: str, value: Any) -> str:
    text = str(int(value)) if isinstance(value, (bool, int)) else _num(value)
    return f"#define {name} {text}\n"


def gains_header(dep: dict[str, Any], *, comments: Sequence[str] = ()) -> str:
    """The C header of ``dep`` (:func:`~ddwmr_twin.controllers.deploy.deployment`)."""
    inner = dep["inner"]
    lat = int(inner["latency_periods"])
    pred = inner["predictor"]
    out = ["/* " + "\n * ".join(["ddwmr-twin: the tuned controller, deployable (C99, "
                                 "<math.h>; build with -ffp-contract=off).", *comments])
           + "\n */\n",
           "#ifndef DDWMR_GAINS_H\n#define DDWMR_GAINS_H\n\n#include <math.h>\n\n",
           "#ifndef M_PI\n#define M_PI 3.14159265358979323846\n#endif\n",
           "#if defined(__GNUC__)\n#define DDWMR_UNUSED __attribute__((unused))\n#else\n"
           "#define DDWMR_UNUSED\n#endif\n\n",
           _define("DDWMR_PERIOD_S", dep["period_s"]),
           _define("DDWMR_RATE_HZ", dep["rate_hz"]),
           _define("DDWMR_LATENCY_PERIODS", lat),
           _define("DDWMR_SENT_SIZE", max(1, lat)),
           _define("DDWMR_SUPPLY_V", inner["supply_voltage_v"]), "\n",
           _array("DDWMR_GEAR_RATIO", inner["gear_ratio"], "design model's gear ratios"),
           _array("DDWMR_C", inner["c"], "C: [nu, omega] from the motor state [i_R, w_R, i_L, "
                  "w_L]"),
           _array("DDWMR_A_D", inner["a_d"], "A_d: the design model's motor + chassis "
                  "model, ZOH at the period"),
           _array("DDWMR_B_D", inner["b_d"], "B_d"),
           _array("DDWMR_PHI", inner["phi"], "Phi: the augmented inner loop [xi; x] the "
                  "gains were placed on"),
           _array("DDWMR_GAMMA", inner["gamma"], "Gamma"),
           _array("DDWMR_K1", inner["k1"], "K1: gain on the integrated error xi [V/m, V/rad]"),
           _array("DDWMR_K1_INV", inner["k1_inv"], "K1^-1 (anti-windup)"),
           _array("DDWMR_K2", inner["k2"], "K2: gain on the motor state [V/A, V s/rad]"),
           _array("DDWMR_K2_FED", inner["k2"] if pred is None else pred["k2"],
                  "the gain the loop applies to the measured motor state (K2, or the "
                  "latency predictor's K2')")]
    if pred is not None:
        blocks = ",\n    ".join(
            "{" + ", ".join("{" + ", ".join(_num(v) for v in row) + "}" for row in g) + "}"
            for g in pred["g_sent"])
        out += [_array("DDWMR_H_REF", pred["h_ref"], "predictor: gain on the reference"),
                "/* predictor: gains on the commands sent, oldest first */\n"
                f"static const double DDWMR_G_SENT[{lat}][2][2] DDWMR_UNUSED = {{\n    "
                f"{blocks}}};\n"]
    out.append(_TYPES)
    if dep["controller"] == "paper":
        o, lim = dep["outer"], dep["limits"]
        out += ["\n", _array("DDWMR_K_FL", o["k_fl"], "K_FL of eq. (15) on [X, dX, Y, dY] "
                             "[1/s^2, 1/s]"),
                _array("DDWMR_OUTER_PHI", o["phi"], "the outer loop's sampled double "
                       "integrator Phi (per axis)"),
                _array("DDWMR_OUTER_GAMMA", o["gamma"], "and its Gamma"),
                _define("DDWMR_VELOCITY_FEEDBACK", _VF[o["velocity_feedback"]]),
                _define("DDWMR_MODEL_ALPHA", o["model_speed_alpha"]),
                _define("DDWMR_NU_MIN", o["nu_min_m_s"]),
                _define("DDWMR_OMEGA_MAX", o["omega_max_rad_s"]),
                _define("DDWMR_SPEED_MAX", o["speed_max_m_s"]),
                _define("DDWMR_SPEED_MIN", o["speed_min_m_s"]),
                _define("DDWMR_ALLOW_REVERSE", bool(o["allow_reverse"])),
                _define("DDWMR_STOP2", o["stop_radius2_m2"]),
                _define("DDWMR_LEAVE2", o["leave_radius2_m2"]),
                _define("DDWMR_REST2", o["rest_speed2_m2_s2"]),
                _define("DDWMR_K_ALIGN", o["align_gain_1_s"]),
                "/* drive limits (traction, caster, supply) */\n",
                _define("DDWMR_A_LO", lim["accel_min_m_s2"]),
                _define("DDWMR_A_HI", lim["accel_max_m_s2"]),
                _define("DDWMR_AL_MAX", lim["yaw_accel_max_rad_s2"]),
                _define("DDWMR_HM", lim["half_mass_kg"]),
                _define("DDWMR_HJ", lim["half_inertia_per_track_kg_m"]),
                _define("DDWMR_N1", lim["traction_per_accel"]),
                _define("DDWMR_MASS", lim["mass_kg"]),
                _define("DDWMR_HALF_TRACK", lim["half_track_m"]),
                _define("DDWMR_U_MAX", lim["voltage_max_v"]),
                _array("DDWMR_N0", lim["traction_n"], "usable traction at rest per wheel [N]"),
                _array("DDWMR_SIDES", lim["sides"], "per side: sign, volts per m/s^2, per "
                       "rad/s^2, per m/s")]
        body = _PAPER
    else:
        k = dep["kanayama"]
        out += ["\n", _define("DDWMR_K_X", k["k_x"]), _define("DDWMR_K_Y", k["k_y"]),
                _define("DDWMR_K_THETA", k["k_theta"]),
                _define("DDWMR_SPEED_MAX", k["speed_max_m_s"]),
                _define("DDWMR_SPEED_MIN", k["speed_min_m_s"]),
                _define("DDWMR_DV", k["accel_step_m_s"]),
                _define("DDWMR_OMEGA_MAX", k["omega_max_rad_s"]),
                _define("DDWMR_AT_REST", k["at_rest_speed_m_s"])]
        body = _KANAYAMA
    state, _, rest = body.partition("} ddwmr_state_t;\n")
    out += [state, "} ddwmr_state_t;\n", _INNER, rest, "\n#endif  /* DDWMR_GAINS_H */\n"]
    return "".join(out)


def write_gains_header(path: str | os.PathLike[str], dep: dict[str, Any], *,
                       comments: Sequence[str] = ()) -> None:
    """Write :func:`gains_header` to ``path`` atomically."""
    atomic_write_text(path, gains_header(dep, comments=comments))
