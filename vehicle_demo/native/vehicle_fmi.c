/* TwoAxleVehicle native runtime: the model's side of the FMI interface (fmi2_model.h, in
 * fmu_src/native); the equations are in vehicle_model.c. Co-simulation (the vehicle's own
 * Runge-Kutta substeps) and model exchange (the host integrates the states).
 *
 * Variables: the table vehicle_demo/vehicle_variables.py, whose value references
 * vehicle_vr.h gives as the first one of each group (vm_vr_<group>) for n channels (4 per
 * rail, in the order of curvetrack_core.channels.rail_channel_names): the rail
 * displacements (inputs, m), the contact forces, their derivatives, the wheel
 * displacements and the roughness under each wheel (outputs), then speed_m_per_s,
 * static_wheel_load_N and lateral_load_N (calculated parameters), then (model exchange)
 * the continuous states and their derivatives.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_model.h"
#include "vehicle_model.h"
#include "vehicle_vr.h"

const char FM_MODEL_NAME[] = "TwoAxleVehicle";
const char FM_RESOURCE_FILE[] = "vehicle_config.txt";
const int FM_MODEL_EXCHANGE = 1;

struct fm_model {
    vm_config cfg;
    vm_sim sim;
    fmi2Type type;
};

#define SAY(...) snprintf(err, errlen, __VA_ARGS__)

fm_model *fm_instantiate(const char *path, const char *guid, fmi2Type type, char *err,
                         size_t errlen)
{
    char expect[64];
    fm_model *c = calloc(1, sizeof *c);
    if (c == NULL) {
        SAY("out of memory");
        return NULL;
    }
    if (vm_config_load(path, &c->cfg, err, errlen) != 0) {
        free(c);
        return NULL;
    }
    snprintf(expect, sizeof expect, "{curvetrack-vehicle-%08lx}", c->cfg.crc);
    if (guid == NULL || strcmp(guid, expect) != 0) {
        SAY("GUID %s does not match the configuration file (expected %s)",
            guid ? guid : "(null)", expect);
        vm_config_free(&c->cfg);
        free(c);
        return NULL;
    }
    vm_sim_init(&c->sim, &c->cfg);
    c->type = type;
    return c;
}

void fm_free(fm_model *c)
{
    if (c == NULL) {
        return;
    }
    vm_config_free(&c->cfg);
    free(c);
}

void fm_reset(fm_model *c) { vm_sim_init(&c->sim, &c->cfg); }

void fm_exit_initialization(fm_model *c)
{
    char err[256];
    /* A roughness that cannot be evaluated at t = 0 shows at the first output or step. */
    (void)vm_sim_start(&c->sim, err, sizeof err);
}

static vm_sizes sizes_of(const fm_model *c)
{
    vm_sizes s;
    s.n = (unsigned)c->sim.n;
    s.n_x = (unsigned)c->sim.nx;
    return s;
}

static fmi2ValueReference n_real(const fm_model *c)
{
    const vm_sizes s = sizes_of(c);
    return vm_vr_end(&s);
}

fmi2Status fm_get_real(fm_model *c, fm_phase ph, double t, const fmi2ValueReference vr[],
                       size_t nvr, fmi2Real value[], char *err, size_t errlen)
{
    double out[4 * VM_MAX_CHANNELS], dx[VM_MAX_STATES];
    const vm_sizes s = sizes_of(c);
    const fmi2ValueReference first_out = vm_vr_force(&s), first_par = vm_vr_parameter(&s);
    const fmi2ValueReference first_x = vm_vr_state(&s), first_dx = vm_vr_derivative(&s);
    int have_out = 0, have_dx = 0;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= n_real(c)) {
            SAY("valueReference %u is not a Real variable (valid: 0..%u)", (unsigned)vr[i],
                (unsigned)n_real(c) - 1);
            return fmi2Error;
        }
    }
    /* Outputs read during initialisation show the equilibrium. */
    if ((ph == FM_INSTANTIATED || ph == FM_INIT) && vm_sim_start(&c->sim, err, errlen) != 0) {
        return fmi2Error;
    }
    if (c->type == fmi2ModelExchange && ph != FM_INSTANTIATED && ph != FM_INIT) {
        c->sim.t = t; /* the integrator's time: the roughness under the wheels */
    }
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        if (r < first_out) {
            value[i] = c->sim.u[r];
        } else if (r < first_par) {
            if (!have_out) {
                if (!c->sim.started) {
                    SAY("outputs are only available from fmi2EnterInitializationMode on");
                    return fmi2Error;
                }
                if (vm_sim_outputs(&c->sim, out, err, errlen) != 0) {
                    return fmi2Error;
                }
                have_out = 1;
            }
            value[i] = out[r - first_out];
        } else if (r == first_par) {
            value[i] = c->cfg.speed;
        } else if (r == first_par + 1) {
            value[i] = c->cfg.W;
        } else if (r < first_x) {
            value[i] = c->cfg.lateral_load;
        } else if (r < first_dx) {
            value[i] = c->sim.x[r - first_x];
        } else {
            if (!have_dx) {
                if (vm_sim_rate(&c->sim, c->sim.t, dx, err, errlen) != 0) {
                    return fmi2Error;
                }
                have_dx = 1;
            }
            value[i] = dx[r - first_dx];
        }
    }
    return fmi2OK;
}

fmi2Status fm_set_real(fm_model *c, fm_phase ph, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[], char *err, size_t errlen)
{
    static const char *dir[2] = {"vertical", "lateral"};
    const vm_sizes s = sizes_of(c);
    const fmi2ValueReference n = vm_vr_force(&s);
    size_t i;
    (void)ph;
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= n) {
            SAY("valueReference %u cannot be set: only the rail displacements (0..%u) are "
                "inputs; the parameters describe the build", (unsigned)vr[i], (unsigned)n - 1);
            return fmi2Error;
        }
        if (!isfinite(value[i])) {
            /* Channel names: curvetrack_core.channels.rail_channel_names. */
            SAY("input rail_disp_%s%s_%u = %g is not finite; inputs must be finite numbers "
                "in m (the previous value is kept)",
                c->cfg.rails == 1 ? "" : (vr[i] < 4 ? "outer_" : "inner_"), dir[vr[i] % 2],
                (unsigned)((vr[i] % 4) / 2 + 1), value[i]);
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; i++) {
        c->sim.u[vr[i]] = value[i];
    }
    return fmi2OK;
}

/* The vehicle has Real variables only: any Boolean or Integer access is refused. */
static fmi2Status none_of(const char *kind, size_t nvr, char *err, size_t errlen)
{
    if (nvr == 0) {
        return fmi2OK;
    }
    SAY("the model has no %s variables", kind);
    return fmi2Error;
}

fmi2Status fm_get_boolean(fm_model *c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[], char *err, size_t errlen)
{
    (void)c;
    (void)vr;
    (void)value;
    return none_of("Boolean", nvr, err, errlen);
}

fmi2Status fm_set_boolean(fm_model *c, fm_phase ph, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[], char *err, size_t errlen)
{
    (void)c;
    (void)ph;
    (void)vr;
    (void)value;
    return none_of("Boolean", nvr, err, errlen);
}

fmi2Status fm_get_integer(fm_model *c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[], char *err, size_t errlen)
{
    (void)c;
    (void)vr;
    (void)value;
    return none_of("Integer", nvr, err, errlen);
}

fmi2Status fm_set_integer(fm_model *c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[], char *err, size_t errlen)
{
    (void)c;
    (void)vr;
    (void)value;
    return none_of("Integer", nvr, err, errlen);
}

const int FM_DIRECTIONAL = 0;

fmi2Status fm_directional_derivative(fm_model *c, fm_phase ph, double t,
                                     const fmi2ValueReference unknown[], size_t n_unknown,
                                     const fmi2ValueReference known[], size_t n_known,
                                     const fmi2Real dv[], fmi2Real dz[], char *err, size_t errlen)
{
    (void)c;
    (void)ph;
    (void)t;
    (void)unknown;
    (void)n_unknown;
    (void)known;
    (void)n_known;
    (void)dv;
    (void)dz;
    SAY("directional derivatives are not provided (providesDirectionalDerivative = false)");
    return fmi2Error;
}

fmi2Status fm_do_step(fm_model *c, double t, double h, char *err, size_t errlen)
{
    char why[512];
    const int rc = vm_sim_step(&c->sim, t, h, why, sizeof why);
    if (rc != 0) {
        SAY("step at t = %.17g s failed: %s", t, why);
        return rc == -2 ? fmi2Discard : fmi2Error;
    }
    return fmi2OK;
}

size_t fm_state_size(const fm_model *c) { return vm_sim_state_size(&c->sim); }
void fm_get_state(const fm_model *c, double *buf) { vm_sim_get_state(&c->sim, buf); }
void fm_set_state(fm_model *c, const double *buf) { vm_sim_set_state(&c->sim, buf); }

/* Co-simulation only (FM_MODEL_EXCHANGE = 0): the plumbing never calls these. */
size_t fm_n_states(const fm_model *c) { return (size_t)c->sim.nx; }

void fm_get_states(fm_model *c, fm_phase ph, double *x)
{
    char err[256];
    /* During initialisation the states show the equilibrium the inputs give. */
    if (ph == FM_INSTANTIATED || ph == FM_INIT) {
        (void)vm_sim_start(&c->sim, err, sizeof err);
    }
    memcpy(x, c->sim.x, sizeof(double) * (size_t)c->sim.nx);
}

void fm_set_states(fm_model *c, const double *x)
{
    memcpy(c->sim.x, x, sizeof(double) * (size_t)c->sim.nx);
}

fmi2Status fm_derivatives(fm_model *c, fm_phase ph, double t, double *dx, char *err,
                          size_t errlen)
{
    if ((ph == FM_INSTANTIATED || ph == FM_INIT) && vm_sim_start(&c->sim, err, errlen) != 0) {
        return fmi2Error;
    }
    if (ph != FM_INSTANTIATED && ph != FM_INIT) {
        c->sim.t = t;
    }
    return vm_sim_rate(&c->sim, c->sim.t, dx, err, errlen) == 0 ? fmi2OK : fmi2Error;
}

/* Typical magnitudes (vehicle_variables.state_table's order): 1 mm (or mrad) for the body
   and wheel coordinates, 0.1 m/s for their rates (a 20 um corrugation at 444 Hz moves a
   wheel at 0.06 m/s), 10 um for the creep states. */
void fm_nominals(const fm_model *c, double *x)
{
    const int creep = c->sim.n / 2, body = (c->sim.nx - creep) / 2;
    int k;
    for (k = 0; k < c->sim.nx; k++) {
        x[k] = k < body ? 1e-3 : k < 2 * body ? 1e-1 : 1e-5;
    }
}
