/*
 * ddwmr.dcmotor: the twin's DC motor with gearbox as a MuJoCo actuator plugin.
 *
 * Per actuator (one plugin instance each), with u the terminal voltage (data.ctrl of the
 * actuator, clipped to +/- supply_voltage_v), h the physics step and omega_m = gear_ratio *
 * (actuator velocity) the motor speed at the start of the step, the motor speed over the step
 * is taken at its middle, extrapolated from the speed at the start of the previous step:
 *
 *   w = omega_m + (omega_m - omega_prev) / 2     (omega_m alone on the first step after a
 *                                                 reset, a change of timestep or a time
 *                                                 jump)
 *
 * and with w held the armature current is integrated exactly over the step:
 *
 *   L di/dt = u - R i - K_e w,   i_ss = (u - K_e w) / R,   tau_e = L / R,
 *   i(t) = i_ss + (i0 - i_ss) exp(-t / tau_e)                  (0 <= t <= h)
 *   i1   = i(h) = i_ss + (i0 - i_ss) exp(-h / tau_e)           (the new current state)
 *   i_mean = (1/h) int_0^h i dt = i_ss + (i0 - i_ss) (1 - exp(-h/tau_e)) tau_e / h
 *   tau  = eta_G i_G (K_t i_mean - B_m w)      (wheel torque, N m, held over the step)
 *
 * so the torque's impulse over the step is the exact one of the current under w. With a
 * current limit (an ideal current-limiting driver) the current follows the exponential until
 * it reaches +/- current_limit_a and is held there: i1 = the limit and i_mean the exact mean
 * of that path (the crossing time t* = tau_e ln((i_ss - i0) / (i_ss - limit))). Second order
 * in h (the previous design, the torque from the end-of-step current under omega_m, was first
 * order: docs/model.md §3). This is, operation for operation,
 * ddwmr_twin.plants.mujoco.actuators.PythonDCMotor, so both give the same numbers.
 * The actuator must drive a hinge joint with gear 1 (the gearbox is i_G here, and the output
 * is the wheel torque): init() refuses anything else in one line naming the actuator, its
 * joint and the accepted value, so the model does not compile (and mj_makeData fails).
 *
 * Plugin state (7 mjtNum per instance; MuJoCo's physics state, so mj_getState / mj_setState,
 * mujoco.rollout and mujoco.batch carry it):
 *   [0] armature current after the last completed step [A]
 *   [1] current at the end of the step under way, computed by compute() [A]
 *   [2] output torque of the step under way [N m]
 *   [3] simulation time at which [0] holds [s]
 *   [4] motor speed at the start of the last completed step [rad/s]
 *   [5] motor speed at the start of the step under way, computed by compute() [rad/s]
 *   [6] timestep of the step [4] began (0: none since the reset) [s]
 * compute() evaluates the motor from [0], [4], [6] and the present velocity and writes [1],
 * [2], [5] and the actuator force; it reads nothing it writes, so mj_forward may run any
 * number of times. advance() (after MuJoCo's integration) commits [1] into [0] and [5] into
 * [4]. Under RK4, compute() runs at every stage of a step; a stage (data.time one of the
 * step's stage times [3] + h/2, [3] + h) applies the torque of the step's start, which holds
 * the torque over the step, as a torque motor whose ctrl is set before mj_step.
 *
 * Time jumps: a compute() at a data.time that is neither [3] nor (under RK4) one of its stage
 * times is the start of a new trajectory (d->time set backwards or forwards, mj_setState of
 * another time without this state, mj_resetDataKeyframe to a keyframe whose time is not 0):
 * the step's memory is dropped ([3] := data.time, [6] := 0, so the motor speed is taken at
 * the step's start, as after mj_resetData) and the step is computed afresh from the current
 * [0], which is physical state and kept. mj_resetData zeroes all 7 (reset()).
 *
 * Config attributes (SI, strings): resistance_ohm, inductance_h, torque_constant_nm_per_a,
 * back_emf_constant_vs, gear_ratio, gear_efficiency, viscous_friction_nms, supply_voltage_v,
 * current_limit_a (empty or "none": no limit). They are parsed at init and again only when an
 * mjData is stepped with a model whose config text differs (mujoco.batch with per-simulation
 * models), and the step constants are recomputed only when the timestep changes.
 *
 * Version check: the library carries the version string ddwmr_dcmotor_abi[] (the plugin's
 * interface version DDWMR_PLUGIN_VERSION, the MuJoCo header version it was compiled against,
 * the number of state values, the source's SHA-256 when the builder passed it), which the
 * Python loader reads from the file before loading it (library.py) and compares with its own
 * expectation (config.PLUGIN_VERSION). DDWMR_PLUGIN_VERSION changes with anything the Python
 * side relies on: the attributes, the state layout, the exported functions, the arithmetic.
 * When loaded, the library registers the plugin only if the libmujoco it is loaded into
 * reports the version of the headers it was compiled against; otherwise it registers nothing,
 * prints one line on stderr (unless DDWMR_TWIN_QUIET_LOAD is set: the Python loader reports
 * it itself) and ddwmr_dcmotor_status() says why.
 */

#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#ifndef DDWMR_BUILT_FOR_MJVERSION
#define DDWMR_BUILT_FOR_MJVERSION mjVERSION_HEADER
#endif

#ifndef DDWMR_PLUGIN_VERSION
#define DDWMR_PLUGIN_VERSION 1
#endif

#ifndef DDWMR_SOURCE_SHA256
#define DDWMR_SOURCE_SHA256 "unknown"
#endif

#define DDWMR_PLUGIN_NAME "ddwmr.dcmotor"
#define DDWMR_NSTATE 7

#define DDWMR_STR_(x) #x
#define DDWMR_STR(x) DDWMR_STR_(x)

/* The version string, read from the file by the Python loader without loading the library
 * (the "@(#)" marker makes it findable; "used" keeps it in the file). */
__attribute__((used)) const char ddwmr_dcmotor_abi[] =
    "@(#)ddwmr.dcmotor plugin_version=" DDWMR_STR(DDWMR_PLUGIN_VERSION)
    " mujoco=" DDWMR_STR(DDWMR_BUILT_FOR_MJVERSION) " nstate=" DDWMR_STR(DDWMR_NSTATE)
    " source_sha256=" DDWMR_SOURCE_SHA256 ";";

enum {
  ATTR_R, ATTR_L, ATTR_KT, ATTR_KE, ATTR_GEAR, ATTR_ETA, ATTR_BM, ATTR_SUPPLY, ATTR_ILIM,
  NATTR
};

static const char* const kAttributes[NATTR] = {
  "resistance_ohm", "inductance_h", "torque_constant_nm_per_a", "back_emf_constant_vs",
  "gear_ratio", "gear_efficiency", "viscous_friction_nms", "supply_voltage_v",
  "current_limit_a"
};

typedef struct {
  int actuator;      /* actuator driven by this instance */
  mjtNum ratio;      /* i_G */
  mjtNum ke;         /* K_e [V s/rad] */
  mjtNum ginv;       /* 1 / R [S] */
  mjtNum eta_ratio;  /* eta_G i_G */
  mjtNum kt;         /* K_t [N m/A] */
  mjtNum bm;         /* B_m [N m s/rad] */
  mjtNum supply;     /* [V] */
  mjtNum ilim;       /* [A]; INFINITY: none */
  mjtNum tau_e;      /* L / R [s] */
  mjtNum dt;         /* timestep of decay and gain [s] */
  mjtNum decay;      /* exp(-dt R / L) */
  mjtNum gain;       /* (1 - decay) L / (R dt): the mean of the decaying part over a step */
  int nconfig;       /* length of the config text these constants come from */
  char* config;      /* that text (the instance's block of mjModel.plugin_attr) */
} Motor;

static char g_status[512] = "not initialised";

/* "" when the plugin is registered, else why not. */
const char* ddwmr_dcmotor_status(void) { return g_status; }

/* mjVERSION_HEADER of the headers this library was compiled against. */
int ddwmr_dcmotor_built_for(void) { return DDWMR_BUILT_FOR_MJVERSION; }

/* the instance's block of config text in m->plugin_attr */
static const char* config_block(const mjModel* m, int instance, int* size) {
  int start = m->plugin_attradr[instance];
  int end = instance + 1 < m->nplugin ? m->plugin_attradr[instance + 1] : m->npluginattr;
  *size = end - start;
  return m->plugin_attr + start;
}

/* parse one attribute into *out; on error write a message into err and return -1 */
static int parse(const mjModel* m, int instance, int attr, mjtNum low, int low_open,
                 mjtNum high, int optional, mjtNum* out, char* err, size_t nerr) {
  const char* text = mj_getPluginConfig(m, instance, kAttributes[attr]);
  if (!text || !text[0] || !strcmp(text, "none")) {
    if (optional) {
      *out = INFINITY;
      return 0;
    }
    snprintf(err, nerr, "%s: config attribute %s is missing (plugin instance %d)",
             DDWMR_PLUGIN_NAME, kAttributes[attr], instance);
    return -1;
  }
  char* end = NULL;
  errno = 0;
  double v = strtod(text, &end);
  while (end && (*end == ' ' || *end == '\t')) end++;
  if (errno || !end || end == text || *end || !isfinite(v) || (low_open ? v <= low : v < low)
      || v > high) {
    snprintf(err, nerr, "%s: config attribute %s = '%s' is invalid (plugin instance %d): "
             "expected a number in %s%g, %g]%s", DDWMR_PLUGIN_NAME, kAttributes[attr], text,
             instance, low_open ? "(" : "[", low, high, optional ? " or none" : "");
    return -1;
  }
  *out = v;
  return 0;
}

/* the step constants for timestep dt (tau_e set) */
static void set_step(Motor* mo, mjtNum dt) {
  mjtNum x = dt / mo->tau_e;
  mo->dt = dt;
  mo->decay = exp(-x);
  mo->gain = -expm1(-x) / x;
}

/* constants of the motor from m's config; 0 or -1 with a message in err */
static int load(const mjModel* m, int instance, Motor* mo, char* err, size_t nerr) {
  mjtNum r, l, kt, ke, ratio, eta, bm, supply, ilim;
  if (parse(m, instance, ATTR_R, 0, 1, 1e6, 0, &r, err, nerr) ||
      parse(m, instance, ATTR_L, 0, 1, 1e3, 0, &l, err, nerr) ||
      parse(m, instance, ATTR_KT, 0, 1, 1e3, 0, &kt, err, nerr) ||
      parse(m, instance, ATTR_KE, 0, 1, 1e3, 0, &ke, err, nerr) ||
      parse(m, instance, ATTR_GEAR, 0, 1, 1e4, 0, &ratio, err, nerr) ||
      parse(m, instance, ATTR_ETA, 0, 1, 1, 0, &eta, err, nerr) ||
      parse(m, instance, ATTR_BM, 0, 0, 1e3, 0, &bm, err, nerr) ||
      parse(m, instance, ATTR_SUPPLY, 0, 1, 1e4, 0, &supply, err, nerr) ||
      parse(m, instance, ATTR_ILIM, 0, 1, 1e5, 1, &ilim, err, nerr)) {
    return -1;
  }
  int size;
  const char* block = config_block(m, instance, &size);
  char* copy = (char*)malloc(size > 0 ? (size_t)size : 1);
  if (!copy) {
    snprintf(err, nerr, "%s: out of memory", DDWMR_PLUGIN_NAME);
    return -1;
  }
  if (size > 0) memcpy(copy, block, (size_t)size);
  free(mo->config);
  mo->config = copy;
  mo->nconfig = size;
  mo->ratio = ratio;
  mo->ke = ke;
  mo->ginv = 1.0 / r;
  mo->eta_ratio = eta * ratio;
  mo->kt = kt;
  mo->bm = bm;
  mo->supply = supply;
  mo->ilim = ilim;
  mo->tau_e = l / r;
  set_step(mo, m->opt.timestep);
  return 0;
}

/* a name for element id of type type: its name, else "#id" */
static const char* name_of(const mjModel* m, int type, int id, char* buf, size_t nbuf) {
  const char* name = mj_id2name(m, type, id);
  if (name && name[0]) return name;
  snprintf(buf, nbuf, "#%d", id);
  return buf;
}

/* 0 if the actuator drives a hinge joint with gear 1, else -1 with a one-line message */
static int check_transmission(const mjModel* m, int actuator, char* err, size_t nerr) {
  char abuf[32], jbuf[32];
  const char* act = name_of(m, mjOBJ_ACTUATOR, actuator, abuf, sizeof(abuf));
  int trn = m->actuator_trntype[actuator];
  int target = m->actuator_trnid[2 * actuator];
  if (trn != mjTRN_JOINT && trn != mjTRN_JOINTINPARENT) {
    const char* kind = trn == mjTRN_SLIDERCRANK ? "slider-crank"
                       : trn == mjTRN_TENDON    ? "tendon"
                       : trn == mjTRN_SITE      ? "site"
                       : trn == mjTRN_BODY      ? "body"
                                                : "non-joint";
    snprintf(err, nerr, "%s: actuator '%s' has a %s transmission; accepted: a hinge joint "
             "(joint=\"...\")", DDWMR_PLUGIN_NAME, act, kind);
    return -1;
  }
  const char* joint = name_of(m, mjOBJ_JOINT, target, jbuf, sizeof(jbuf));
  int type = m->jnt_type[target];
  if (type != mjJNT_HINGE) {
    const char* kind = type == mjJNT_FREE ? "free" : type == mjJNT_BALL ? "ball"
                       : type == mjJNT_SLIDE ? "slide" : "non-hinge";
    snprintf(err, nerr, "%s: actuator '%s' drives joint '%s', a %s joint; accepted: a hinge "
             "joint", DDWMR_PLUGIN_NAME, act, joint, kind);
    return -1;
  }
  mjtNum gear = m->actuator_gear[6 * actuator];
  if (gear != 1.0) {
    snprintf(err, nerr, "%s: actuator '%s' on joint '%s' has gear %.17g; accepted: gear 1 "
             "(the gearbox is the config attribute gear_ratio)", DDWMR_PLUGIN_NAME, act, joint,
             gear);
    return -1;
  }
  return 0;
}

static int nstate(const mjModel* m, int instance) {
  (void)m;
  (void)instance;
  return DDWMR_NSTATE;
}

static void reset(const mjModel* m, mjtNum* state, void* data, int instance) {
  (void)m;
  (void)data;
  (void)instance;
  memset(state, 0, DDWMR_NSTATE * sizeof(mjtNum));
}

static int init(const mjModel* m, mjData* d, int instance) {
  int actuator = -1, count = 0;
  for (int i = 0; i < m->nu; i++) {
    if (m->actuator_plugin[i] == instance) {
      actuator = i;
      count++;
    }
  }
  if (count != 1) {
    mju_warning("%s: plugin instance %d drives %d actuators; it must drive exactly one",
                DDWMR_PLUGIN_NAME, instance, count);
    return -1;
  }
  if (m->actuator_actnum[actuator] != 0) {
    mju_warning("%s: actuator %d has actdim %d; it must be 0 (the current is plugin state)",
                DDWMR_PLUGIN_NAME, actuator, m->actuator_actnum[actuator]);
    return -1;
  }
  char why[400];
  if (check_transmission(m, actuator, why, sizeof(why))) {
    mju_warning("%s", why);
    return -1;
  }
  Motor* mo = (Motor*)calloc(1, sizeof(Motor));
  if (!mo) {
    mju_warning("%s: out of memory", DDWMR_PLUGIN_NAME);
    return -1;
  }
  char err[400];
  if (load(m, instance, mo, err, sizeof(err))) {
    mju_warning("%s", err);
    free(mo->config);
    free(mo);
    return -1;
  }
  mo->actuator = actuator;
  d->plugin_data[instance] = (uintptr_t)mo;
  return 0;
}

static void destroy(mjData* d, int instance) {
  Motor* mo = (Motor*)d->plugin_data[instance];
  if (mo) {
    free(mo->config);
    free(mo);
  }
  d->plugin_data[instance] = 0;
}

static void copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  const Motor* from = (const Motor*)src->plugin_data[instance];
  Motor* mo = (Motor*)dest->plugin_data[instance];   /* dest's own, if it has one */
  if (!from) return;
  if (!mo) {
    mo = (Motor*)calloc(1, sizeof(Motor));
    if (!mo) mju_error("%s: out of memory", DDWMR_PLUGIN_NAME);
    dest->plugin_data[instance] = (uintptr_t)mo;
  }
  char* text = (char*)malloc(from->nconfig > 0 ? (size_t)from->nconfig : 1);
  if (!text) mju_error("%s: out of memory", DDWMR_PLUGIN_NAME);
  if (from->nconfig > 0) memcpy(text, from->config, (size_t)from->nconfig);
  free(mo->config);
  *mo = *from;
  mo->config = text;
}

/* the constants match m (a batch may step this mjData with another model) */
static void refresh(const mjModel* m, int instance, Motor* mo) {
  int size;
  const char* block = config_block(m, instance, &size);
  if (size != mo->nconfig || memcmp(block, mo->config, (size_t)size)) {
    char err[400];
    if (load(m, instance, mo, err, sizeof(err))) mju_error("%s", err);
    mo->actuator = -1;
    for (int i = 0; i < m->nu; i++) {
      if (m->actuator_plugin[i] == instance) mo->actuator = i;
    }
    if (mo->actuator < 0) mju_error("%s: no actuator for plugin instance %d",
                                    DDWMR_PLUGIN_NAME, instance);
  } else if (m->opt.timestep != mo->dt) {
    set_step(mo, m->opt.timestep);
  }
}

/* One step of the motor from current i0 [A] under voltage u [V] at mid-step motor speed w
 * [rad/s]: the current at the step's end into *i1, the torque (from the step's mean current)
 * returned. Operation for operation PythonDCMotor._step. */
static mjtNum step_motor(const Motor* mo, mjtNum i0, mjtNum u, mjtNum w, mjtNum* i1) {
  mjtNum lim = mo->ilim;
  mjtNum ss = (u - mo->ke * w) * mo->ginv;
  if (i0 < -lim) {
    i0 = -lim;
  } else if (i0 > lim) {
    i0 = lim;
  }
  mjtNum end = ss + (i0 - ss) * mo->decay;
  mjtNum mean;
  if (end > lim) {           /* reaches +lim within the step (ss > lim), held there */
    mjtNum t = mo->tau_e * log((ss - i0) / (ss - lim));
    mean = lim + ((ss - lim) * t - mo->tau_e * (lim - i0)) / mo->dt;
    end = lim;
  } else if (end < -lim) {   /* reaches -lim */
    mjtNum t = mo->tau_e * log((ss - i0) / (ss + lim));
    mean = -lim + ((ss + lim) * t + mo->tau_e * (lim + i0)) / mo->dt;
    end = -lim;
  } else {
    mean = ss + (i0 - ss) * mo->gain;
  }
  *i1 = end;
  return mo->eta_ratio * (mo->kt * mean - mo->bm * w);
}

/* whether time is a stage time of the RK4 step of length h from start (mj_RungeKutta's
 * start + C h with C = 1/2, 1/2, 1; to within a few ulps, whatever MuJoCo's build contracts) */
static int rk4_stage(mjtNum time, mjtNum start, mjtNum h) {
  mjtNum tol = 8.0 * DBL_EPSILON * (fabs(start) + h);
  return fabs(time - (start + 0.5 * h)) <= tol || fabs(time - (start + h)) <= tol;
}

static void compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  Motor* mo = (Motor*)d->plugin_data[instance];
  mjtNum* s = d->plugin_state + m->plugin_stateadr[instance];
  mjtNum tau;
  if (d->time != s[3] && m->opt.integrator == mjINT_RK4
      && rk4_stage(d->time, s[3], m->opt.timestep)) {
    tau = s[2];                         /* an RK4 stage: the torque is held over the step */
  } else {
    if (d->time != s[3]) {              /* a time jump: a new trajectory from the current */
      s[3] = d->time;
      s[6] = 0.0;
    }
    refresh(m, instance, mo);
    mjtNum u = d->ctrl[mo->actuator];
    u = u < -mo->supply ? -mo->supply : (u > mo->supply ? mo->supply : u);
    mjtNum w0 = mo->ratio * d->actuator_velocity[mo->actuator];
    mjtNum w = s[6] == mo->dt ? w0 + 0.5 * (w0 - s[4]) : w0;
    mjtNum i1;
    tau = step_motor(mo, s[0], u, w, &i1);
    s[1] = i1;
    s[2] = tau;
    s[5] = w0;
  }
  d->actuator_force[mo->actuator] = tau;
}

static void advance(const mjModel* m, mjData* d, int instance) {
  Motor* mo = (Motor*)d->plugin_data[instance];
  mjtNum* s = d->plugin_state + m->plugin_stateadr[instance];
  s[0] = s[1];
  s[3] = d->time;
  s[4] = s[5];
  s[6] = mo->dt;
}

/* Whether a drive wheel slides (MujocoPlant._sliding_now, operation for operation): per wheel
 * (right, left), with (wx, wy) its body's angular and (vx, vy) its linear velocity, x and y,
 * at sensordata[wheel_adr[2k]] and sensordata[wheel_adr[2k + 1]], and r = slide[k] its radius,
 * the velocity of the point below its centre, (vx - r wy, vy + r wx), has a squared speed
 * above slide[2] (or NaN). */
int ddwmr_sliding(const mjData* d, const int* wheel_adr, const double* slide) {
  for (int k = 0; k < 2; k++) {
    const mjtNum* w = d->sensordata + wheel_adr[2 * k];
    const mjtNum* v = d->sensordata + wheel_adr[2 * k + 1];
    mjtNum dx = v[0] - slide[k] * w[1];
    mjtNum dy = v[1] + slide[k] * w[0];
    if (!(dx * dx + dy * dy <= slide[2])) {
      return 1;
    }
  }
  return 0;
}

/* The MuJoCo plant's control period in one call (ddwmr_twin/plants/mujoco/stepping.py,
 * call for call): the first physics step from the stages the previous period (or mj_forward)
 * left computed (mj_checkPos and mj_checkVel as mj_step starts, then mj_step2; under RK4,
 * which mj_step2 does not support, the rest of mj_step from the velocity stage), nstep - 1 x
 * mj_step, then mj_step1, so that the new state's
 * positions, velocities and sensors are computed. Returns 0; 1 if MuJoCo has counted an
 * instability warning (bad qacc, qvel, qpos or ctrl) since the last reset; 2 if the chassis
 * is tilted beyond the limit: with (x, y) the free joint's quaternion components at
 * qpos[tilt_adr], qpos[tilt_adr + 1], not 1 - 2 (x^2 + y^2) >= cos_tip (NaN included); else
 * 4 if a drive wheel slides at the new state (ddwmr_sliding). */
int ddwmr_period(const mjModel* m, mjData* d, int nstep, int tilt_adr, double cos_tip,
                 const int* wheel_adr, const double* slide) {
  mj_checkPos(m, d);          /* as mj_step does first: the state may have been edited */
  mj_checkVel(m, d);
  if (m->opt.integrator == mjINT_RK4) {
    mj_forwardSkip(m, d, mjSTAGE_VEL, 0);
    mj_checkAcc(m, d);
    mj_RungeKutta(m, d, 4);
  } else {
    mj_step2(m, d);
  }
  for (int k = 1; k < nstep; k++) {
    mj_step(m, d);
  }
  mj_step1(m, d);
  if (d->warning[mjWARN_BADQACC].number || d->warning[mjWARN_BADQVEL].number
      || d->warning[mjWARN_BADQPOS].number || d->warning[mjWARN_BADCTRL].number) {
    return 1;
  }
  mjtNum qx = d->qpos[tilt_adr], qy = d->qpos[tilt_adr + 1];
  if (!(1.0 - 2.0 * (qx * qx + qy * qy) >= cos_tip)) {
    return 2;
  }
  return ddwmr_sliding(d, wheel_adr, slide) ? 4 : 0;
}

mjPLUGIN_LIB_INIT(ddwmr_dcmotor) {
  int running = mj_version();
  if (running != DDWMR_BUILT_FOR_MJVERSION) {
    snprintf(g_status, sizeof(g_status),
             "%s was built for MuJoCo %d.%d.%d but is loaded into MuJoCo %s: not registered; "
             "rebuild it against this MuJoCo", DDWMR_PLUGIN_NAME,
             DDWMR_BUILT_FOR_MJVERSION / 1000000, DDWMR_BUILT_FOR_MJVERSION / 1000 % 1000,
             DDWMR_BUILT_FOR_MJVERSION % 1000, mj_versionString());
    const char* quiet = getenv("DDWMR_TWIN_QUIET_LOAD");
    if (!quiet || !quiet[0]) fprintf(stderr, "%s\n", g_status);
    return;
  }
  if (mjp_getPlugin(DDWMR_PLUGIN_NAME, NULL)) {
    snprintf(g_status, sizeof(g_status),
             "a plugin named %s is already registered (by another copy of the library): not "
             "registered again", DDWMR_PLUGIN_NAME);
    return;
  }
  mjpPlugin p;
  mjp_defaultPlugin(&p);
  p.name = DDWMR_PLUGIN_NAME;
  p.capabilityflags |= mjPLUGIN_ACTUATOR;
  p.nattribute = NATTR;
  p.attributes = kAttributes;
  p.nstate = nstate;
  p.init = init;
  p.destroy = destroy;
  p.copy = copy;
  p.reset = reset;
  p.compute = compute;
  p.advance = advance;
  mjp_registerPlugin(&p);
  g_status[0] = '\0';
}
