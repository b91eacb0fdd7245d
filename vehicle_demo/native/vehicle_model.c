/* TwoAxleVehicle native runtime: configuration reader and the vehicle equations. See
 * vehicle_model.h; each function names the Python function it transcribes. C99, libc and
 * libm only. */
#include "vehicle_model.h"

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sealed_file.h"

#define G_ACC 9.81
#define VM_PI 3.141592653589793 /* math.pi */

/* ------------------------------------------------------------------ configuration */

#define FAIL(...)                                  \
    do {                                           \
        snprintf(err, errlen, __VA_ARGS__);        \
        goto fail;                                 \
    } while (0)

static const char *const SCHEMAS[] = {"curvetrack-vehicle/3", NULL};

/* The one-number records of the configuration and the fields they set. */
static const struct {
    const char *key;
    size_t offset;
} SCALARS[] = {
    {"speed_m_per_s", offsetof(vm_config, speed)},
    {"lateral_load_N", offsetof(vm_config, lateral_load)},
    {"rail_distance_m", offsetof(vm_config, rail_distance)},
    {"h_cg_m", offsetof(vm_config, h_cg)},
};

/* Index in SCALARS of line's record, or -1. */
static int scalar_record(const char *line)
{
    int k;
    for (k = 0; k < (int)(sizeof SCALARS / sizeof SCALARS[0]); k++) {
        if (sf_starts(line, SCALARS[k].key)) {
            return k;
        }
    }
    return -1;
}

/* vehicle.VehicleParams and the constructors of VehicleModel and TwoRailModel. */
static void derive(vm_config *c)
{
    const double e_star = c->E / (2 * (1 - c->nu * c->nu));
    c->W = (c->sprung_mass + c->unsprung_mass) * G_ACC;
    c->C_H = 4.0 / 3.0 * e_star * sqrt(sqrt(c->wheel_radius * c->rail_head_radius));
    c->c_yc = c->f22 / c->speed;
    c->a = c->wheelbase / 2;
    c->J = 2 * c->sprung_mass * (c->a * c->a);
    c->Ms = 2 * c->sprung_mass;
    c->mw = c->unsprung_mass;
    c->d = 1.0; /* two_rail.TwoRailModel spring_half_track */
    c->Mc = 4 * c->sprung_mass;
    c->J2 = c->Mc * (c->a * c->a);
    c->Ixx = c->Mc * (c->d * c->d);
    c->mw2 = 2 * c->unsprung_mass;
    c->Iw = c->mw2 * ((c->rail_distance / 2) * (c->rail_distance / 2));
    c->M_roll = 2 * c->lateral_load * c->h_cg;
    c->dQ = c->lateral_load * c->h_cg / c->rail_distance;
}

int vm_config_load(const char *path, vm_config *c, char *err, size_t errlen)
{
    sf_reader r;
    char *line;
    double v[13];
    int k;
    int have_vehicle = 0, have_profile = 0;
    size_t i;

    memset(c, 0, sizeof *c);
    if (sf_open(&r, path, SCHEMAS, err, errlen) != 0) {
        return -1;
    }
    c->crc = r.crc;
    while ((line = sf_next_line(&r)) != NULL) {
        if (sf_starts(line, "rails")) {
            c->rails = atoi(line + 6);
        } else if (sf_starts(line, "substep_rate_per_s")) {
            if (sf_numbers(line + 19, &c->substep_rate, 1) != 0 || !(c->substep_rate > 0) ||
                c->substep_rate > VM_MAX_SUBSTEP_RATE) {
                FAIL("resource %s is invalid: substep_rate_per_s must be a number in (0, %g] "
                     "1/s (line %d)", path, VM_MAX_SUBSTEP_RATE, r.line);
            }
        } else if ((k = scalar_record(line)) >= 0) {
            const char *key = SCALARS[k].key;
            if (sf_numbers(line + strlen(key), (double *)((char *)c + SCALARS[k].offset), 1)) {
                FAIL("resource %s is invalid: bad %s at line %d", path, key, r.line);
            }
        } else if (sf_starts(line, "vehicle")) {
            if (sf_numbers(line + 7, v, 13) != 0) {
                FAIL("resource %s is invalid: the vehicle record needs 13 numbers (line %d)",
                     path, r.line);
            }
            c->sprung_mass = v[0];
            c->unsprung_mass = v[1];
            c->wheelbase = v[2];
            c->kz = v[3];
            c->cz = v[4];
            c->ky = v[5];
            c->cy = v[6];
            c->wheel_radius = v[7];
            c->rail_head_radius = v[8];
            c->E = v[9];
            c->nu = v[10];
            c->f22 = v[11];
            c->k_lateral_contact = v[12];
            for (i = 0; i < 13; i++) {
                /* Every parameter is a positive quantity except the damping (>= 0) and
                   Poisson's ratio (0..0.5). */
                const int damping = i == 4 || i == 6;
                if (i == 10 ? !(v[i] >= 0 && v[i] < 0.5) : damping ? !(v[i] >= 0) : !(v[i] > 0)) {
                    FAIL("resource %s is invalid: vehicle parameter %d = %g out of range "
                         "(line %d)", path, (int)i + 1, v[i], r.line);
                }
            }
            have_vehicle = 1;
        } else if (sf_starts(line, "roughness")) {
            char *kind = line + 10;
            have_profile = 1;
            if (sf_starts(kind, "none")) {
                c->kind = VM_NONE;
            } else if (sf_starts(kind, "sinusoid")) {
                c->kind = VM_SINUSOID;
                if (sf_numbers(kind + 8, c->prof, 2) != 0 || !(c->prof[1] > 0)) {
                    FAIL("resource %s is invalid: bad sinusoid record at line %d", path, r.line);
                }
            } else if (sf_starts(kind, "dipped_joint")) {
                c->kind = VM_DIPPED_JOINT;
                if (sf_numbers(kind + 12, c->prof, 3) != 0 || !(c->prof[1] > 0)) {
                    FAIL("resource %s is invalid: bad dipped_joint record at line %d", path, r.line);
                }
            } else if (sf_starts(kind, "table")) {
                size_t total;
                c->kind = VM_TABLE;
                /* "table x0 dx n k": k rows of n heights (k = 1: both rails alike; 2: the
                   outer rail's, then the inner's) follow, one value per line of at least two
                   bytes: n·k cannot exceed what is left of the file (an absurd n would ask
                   for gigabytes first). */
                if (sf_numbers(kind + 5, v, 4) != 0 || !(v[1] > 0) || !(v[2] >= 2) ||
                    v[2] != floor(v[2]) || !(v[3] == 1 || v[3] == 2) ||
                    v[2] * v[3] > (double)(r.end - r.p) / 2.0) {
                    FAIL("resource %s is invalid: bad roughness table record at line %d", path,
                         r.line);
                }
                c->prof[0] = v[0];
                c->prof[1] = v[1];
                c->n_table = (size_t)v[2];
                c->n_rows = (size_t)v[3];
                total = c->n_table * c->n_rows;
                c->table = malloc(sizeof(double) * total);
                if (c->table == NULL) {
                    FAIL("out of memory reading %s", path);
                }
                for (i = 0; i < total; i++) {
                    line = sf_next_line(&r);
                    if (line == NULL || sf_numbers(line, c->table + i, 1) != 0) {
                        FAIL("resource %s is invalid: bad roughness value at line %d", path,
                             r.line);
                    }
                }
            } else {
                FAIL("resource %s is invalid: unknown roughness type at line %d", path, r.line);
            }
        } else {
            FAIL("resource %s is invalid: unknown record at line %d", path, r.line);
        }
    }
    if (!have_vehicle || !have_profile || (c->rails != 1 && c->rails != 2) || !(c->substep_rate > 0) ||
        !(c->speed > 0) || !(c->rail_distance > 0)) {
        FAIL("resource %s is invalid: the configuration is incomplete or inconsistent", path);
    }
    derive(c);
    sf_close(&r);
    return 0;
fail:
    sf_close(&r);
    vm_config_free(c);
    return -1;
}

void vm_config_free(vm_config *c)
{
    free(c->table);
    c->table = NULL;
}

/* ------------------------------------------------------------------ roughness */

/* roughness: Sinusoid/DippedJoint/_Uniform.height (m, positive downward) on rail 0
   (outer) or 1 (inner); a table with one row serves both rails. */
static int height(const vm_config *c, double x, int rail, double *out, char *err, size_t errlen)
{
    switch (c->kind) {
    case VM_NONE:
        *out = 0.0;
        return 0;
    case VM_SINUSOID:
        *out = c->prof[0] * sin(2 * VM_PI * x / c->prof[1]);
        return 0;
    case VM_DIPPED_JOINT: {
        const double s = x - c->prof[2];
        *out = (0.0 <= s && s <= c->prof[1])
                   ? 0.5 * c->prof[0] * (1 - cos(2 * VM_PI * s / c->prof[1]))
                   : 0.0;
        return 0;
    }
    case VM_TABLE: {
        const double u = (x - c->prof[0]) / c->prof[1];
        double w;
        long i;
        if (!(u > -1.0) || !(u < (double)c->n_table)) {
            i = -1;
        } else {
            i = (long)u; /* truncation toward zero, as Python's int() */
        }
        if (i < 0 || (size_t)i >= c->n_table - 1) {
            snprintf(err, errlen, "position %g m is outside the synthesised roughness profile",
                     x);
            return -1;
        }
        {
            const double *row = c->table + ((size_t)rail < c->n_rows ? (size_t)rail : 0) * c->n_table;
            w = u - (double)i;
            *out = row[i] * (1 - w) + row[i + 1] * w;
        }
        return 0;
    }
    }
    return -1;
}

/* simulator.VehicleSimulator.roughness: under each wheel at time t. */
static int roughness(const vm_sim *s, double t, double *r, char *err, size_t errlen)
{
    const vm_config *c = s->cfg;
    const double x = c->speed * t, b = c->wheelbase;
    const double off[4] = {0.0, b, 0.0, b};
    int k;
    /* Wheels 1, 2 of the outer rail, then of the inner (simulator: model.wheel_rails). */
    for (k = 0; k < s->n / 2; k++) {
        if (height(c, x - off[k], k / 2, r + k, err, errlen) != 0) {
            return -1;
        }
    }
    return 0;
}

/* ------------------------------------------------------------------ contact and dynamics */

/* vehicle.hertz_force */
static void hertz(double C_H, double d, double *F, double *k)
{
    double s;
    if (d <= 0.0) {
        *F = 0.0;
        *k = 0.0;
        return;
    }
    s = sqrt(d);
    *F = C_H * d * s;
    *k = 1.5 * C_H * s;
}

/* two_rail.TwoRailModel._ch */
static int ch(int j, int i, int d) { return 4 * j + 2 * i + d; }

/* VehicleModel.contact / TwoRailModel.contact: forces, dF/du, wheel displacements. */
static void contact(const vm_sim *s, const double *x, const double *u, const double *r,
                    double *F, double *dF, double *wheel)
{
    const vm_config *c = s->cfg;
    const double kc = c->k_lateral_contact;
    if (c->rails == 1) {
        double f, k;
        hertz(c->C_H, x[2] - u[0] - r[0], &f, &k);
        F[0] = f;
        dF[0] = -k;
        hertz(c->C_H, x[3] - u[2] - r[1], &f, &k);
        F[2] = f;
        dF[2] = -k;
        F[1] = c->lateral_load + kc * (x[4] - u[1] - x[12]);
        F[3] = c->lateral_load + kc * (x[5] - u[3] - x[13]);
        dF[1] = dF[3] = -kc;
        if (wheel) {
            wheel[0] = x[2];
            wheel[1] = x[3];
        }
    } else {
        const double sd = c->rail_distance;
        const double *creep = x + 18;
        int i, j;
        for (j = 0; j < 2; j++) {
            const double sign = j == 0 ? 1.0 : -1.0;
            for (i = 0; i < 2; i++) {
                const double zs = x[3 + 2 * i], phi = x[4 + 2 * i], ys = x[7 + i];
                const double w = zs + sign * 0.5 * sd * phi;
                const double off = j == 0 ? 0.0 : s->y_off[i];
                double f, k, e;
                hertz(c->C_H, w - u[ch(j, i, 0)] - r[2 * j + i], &f, &k);
                F[ch(j, i, 0)] = f;
                dF[ch(j, i, 0)] = -k;
                e = kc * (ys - u[ch(j, i, 1)] - off - creep[2 * j + i]);
                F[ch(j, i, 1)] = (j == 0 ? c->lateral_load : 0.0) + e;
                dF[ch(j, i, 1)] = -kc;
            }
        }
        if (wheel) {
            wheel[0] = x[3] + 0.5 * sd * x[4];
            wheel[1] = x[5] + 0.5 * sd * x[6];
            wheel[2] = x[3] - 0.5 * sd * x[4];
            wheel[3] = x[5] - 0.5 * sd * x[6];
        }
    }
}

/* VehicleModel.derivative (one rail). */
static void rate1(const vm_sim *s, const double *x, const double *u, const double *r, double *dx)
{
    const vm_config *c = s->cfg;
    const double zc = x[0], th = x[1], z1 = x[2], z2 = x[3], y1 = x[4], y2 = x[5];
    const double vzc = x[6], vth = x[7], vz1 = x[8], vz2 = x[9], vy1 = x[10], vy2 = x[11];
    const double c1 = x[12], c2 = x[13];
    const double zr1 = u[0], zr2 = u[2], yr1 = u[1], yr2 = u[3], r1 = r[0], r2 = r[1];
    const double a = c->a, kc = c->k_lateral_contact, Ms = c->Ms, mw = c->mw;
    const double s1 = c->kz * (z1 - zc - a * th) + c->cz * (vz1 - vzc - a * vth);
    const double s2 = c->kz * (z2 - zc + a * th) + c->cz * (vz2 - vzc + a * vth);
    double f1, f2, k;
    double e1, e2;
    hertz(c->C_H, z1 - zr1 - r1, &f1, &k);
    hertz(c->C_H, z2 - zr2 - r2, &f2, &k);
    e1 = kc * (y1 - yr1 - c1);
    e2 = kc * (y2 - yr2 - c2);
    dx[0] = vzc;
    dx[1] = vth;
    dx[2] = vz1;
    dx[3] = vz2;
    dx[4] = vy1;
    dx[5] = vy2;
    dx[6] = G_ACC + (s1 + s2) / Ms;
    dx[7] = a * (s1 - s2) / c->J;
    dx[8] = G_ACC - (s1 + f1) / mw;
    dx[9] = G_ACC - (s2 + f2) / mw;
    dx[10] = (-c->ky * (y1 - s->y0[0]) - c->cy * vy1 - e1) / mw;
    dx[11] = (-c->ky * (y2 - s->y0[1]) - c->cy * vy2 - e2) / mw;
    dx[12] = e1 / c->c_yc;
    dx[13] = e2 / c->c_yc;
}

/* TwoRailModel.rate (both rails). */
static void rate2(const vm_sim *s, const double *x, const double *u, const double *r, double *dx)
{
    const vm_config *c = s->cfg;
    const double zc = x[0], th = x[1], psi = x[2];
    const double zw[2] = {x[3], x[5]}, fw[2] = {x[4], x[6]}, ys[2] = {x[7], x[8]};
    const double *v = x + 9;
    const double vzc = v[0], vth = v[1], vpsi = v[2];
    const double vzw[2] = {v[3], v[5]}, vfw[2] = {v[4], v[6]}, vys[2] = {v[7], v[8]};
    const double a = c->a, d = c->d, sd = c->rail_distance;
    double F[8], dF[8];
    double acc_c = c->Mc * G_ACC, mom_th = 0.0, mom_psi = c->M_roll;
    double wz[2] = {c->mw2 * G_ACC, c->mw2 * G_ACC}, wphi[2] = {0.0, 0.0}, lat[2];
    int i, j, k;
    contact(s, x, u, r, F, dF, NULL);
    for (i = 0; i < 2; i++) {
        const double si = i == 0 ? 1.0 : -1.0;
        for (k = 0; k < 2; k++) {
            const double sign = k == 0 ? 1.0 : -1.0;
            const double e = zw[i] + sign * d * fw[i] - (zc + sign * d * psi + si * a * th);
            const double ev =
                vzw[i] + sign * d * vfw[i] - (vzc + sign * d * vpsi + si * a * vth);
            const double S = c->kz * e + c->cz * ev;
            acc_c += S;
            mom_th += si * a * S;
            mom_psi += sign * d * S;
            wz[i] -= S;
            wphi[i] -= sign * d * S;
        }
    }
    for (i = 0; i < 2; i++) {
        for (j = 0; j < 2; j++) {
            const double sign = j == 0 ? 1.0 : -1.0;
            const double Fv = F[ch(j, i, 0)];
            wz[i] -= Fv;
            wphi[i] -= sign * 0.5 * sd * Fv;
        }
    }
    for (i = 0; i < 2; i++) {
        lat[i] = c->lateral_load - 2 * c->ky * (ys[i] - s->y0[i]) - 2 * c->cy * vys[i];
        for (j = 0; j < 2; j++) {
            const double e = F[ch(j, i, 1)] - (j == 0 ? c->lateral_load : 0.0);
            lat[i] -= F[ch(j, i, 1)];
            dx[18 + 2 * j + i] = e / c->c_yc;
        }
    }
    for (k = 0; k < 9; k++) {
        dx[k] = v[k];
    }
    dx[9] = acc_c / c->Mc;
    dx[10] = mom_th / c->J2;
    dx[11] = mom_psi / c->Ixx;
    dx[12] = wz[0] / c->mw2;
    dx[13] = wphi[0] / c->Iw;
    dx[14] = wz[1] / c->mw2;
    dx[15] = wphi[1] / c->Iw;
    dx[16] = lat[0] / c->mw2;
    dx[17] = lat[1] / c->mw2;
}

static void rate(const vm_sim *s, const double *x, const double *u, const double *r, double *dx)
{
    if (s->cfg->rails == 1) {
        rate1(s, x, u, r, dx);
    } else {
        rate2(s, x, u, r, dx);
    }
}

/* ------------------------------------------------------------------ simulator */

void vm_sim_init(vm_sim *s, const vm_config *cfg)
{
    memset(s, 0, sizeof *s);
    s->cfg = cfg;
    s->n = 4 * cfg->rails;
    s->nx = cfg->rails == 1 ? 14 : 22;
}

/* VehicleModel.equilibrium / TwoRailModel.state_equilibrium. */
static void equilibrium(vm_sim *s, const double *u, const double *r)
{
    const vm_config *c = s->cfg;
    memset(s->x, 0, sizeof s->x);
    if (c->rails == 1) {
        const double dz = pow(c->W / c->C_H, 2.0 / 3.0);
        const double z1 = u[0] + r[0] + dz, z2 = u[2] + r[1] + dz;
        const double defl = c->sprung_mass * G_ACC / c->kz;
        s->x[0] = 0.5 * (z1 + z2) + defl;
        s->x[1] = (z1 - z2) / (2 * c->a);
        s->x[2] = z1;
        s->x[3] = z2;
        s->x[4] = u[1];
        s->x[5] = u[3];
        s->y0[0] = u[1];
        s->y0[1] = u[3];
    } else {
        double z[2], phi[2], rhs[4], e_out, e_in;
        const double g = G_ACC;
        int i, j, k = 0;
        for (i = 0; i < 2; i++) {
            double w[2];
            for (j = 0; j < 2; j++) {
                const double sign = j == 0 ? 1.0 : -1.0;
                const double F = c->W + sign * c->dQ;
                const double delta = pow(F / c->C_H, 2.0 / 3.0);
                w[j] = u[ch(j, i, 0)] + r[2 * j + i] + delta;
            }
            z[i] = 0.5 * (w[0] + w[1]);
            phi[i] = (w[0] - w[1]) / c->rail_distance;
        }
        e_out = (-c->Mc * g / 4 - c->M_roll / (4 * c->d)) / c->kz;
        e_in = (-c->Mc * g / 4 + c->M_roll / (4 * c->d)) / c->kz;
        for (i = 0; i < 2; i++) {
            for (j = 0; j < 2; j++) {
                const double sign = j == 0 ? 1.0 : -1.0;
                rhs[k++] = z[i] + sign * c->d * phi[i] - (j == 0 ? e_out : e_in);
            }
        }
        /* Least squares for rows [1, s_i a, sign d] (s_i, sign = +-1): the columns are
           orthogonal, so the normal equations are diagonal. */
        s->x[0] = (rhs[0] + rhs[1] + rhs[2] + rhs[3]) / 4;
        s->x[1] = (rhs[0] + rhs[1] - rhs[2] - rhs[3]) / (4 * c->a);
        s->x[2] = (rhs[0] - rhs[1] + rhs[2] - rhs[3]) / (4 * c->d);
        s->x[3] = z[0];
        s->x[4] = phi[0];
        s->x[5] = z[1];
        s->x[6] = phi[1];
        s->x[7] = u[ch(0, 0, 1)];
        s->x[8] = u[ch(0, 1, 1)];
        s->y0[0] = s->x[7];
        s->y0[1] = s->x[8];
        s->y_off[0] = s->x[7] - u[ch(1, 0, 1)];
        s->y_off[1] = s->x[8] - u[ch(1, 1, 1)];
    }
}

int vm_sim_start(vm_sim *s, char *err, size_t errlen)
{
    double r[4];
    if (roughness(s, 0.0, r, err, errlen) != 0) {
        return -1;
    }
    equilibrium(s, s->u, r);
    memcpy(s->u_prev, s->u, sizeof s->u);
    s->h_prev = 0.0;
    s->t = 0.0;
    s->started = 1;
    return 0;
}

int vm_sim_outputs(const vm_sim *s, double *out, char *err, size_t errlen)
{
    const int n = s->n;
    double r[4];
    if (roughness(s, s->t, r, err, errlen) != 0) {
        return -1;
    }
    contact(s, s->x, s->u, r, out, out + n, out + 2 * n);
    memcpy(out + 2 * n + n / 2, r, sizeof(double) * (size_t)(n / 2));
    return 0;
}

/* The rate at time offset tau within the step from t (simulator.VehicleSimulator.step.f). */
static int rate_at(const vm_sim *s, const double *x, double t, double tau, const double *u0,
                   const double *vr, double *dx, char *err, size_t errlen)
{
    double u[VM_MAX_CHANNELS], r[4];
    int k;
    for (k = 0; k < s->n; k++) {
        u[k] = u0[k] + vr[k] * tau;
    }
    if (roughness(s, t + tau, r, err, errlen) != 0) {
        return -1;
    }
    rate(s, x, u, r, dx);
    return 0;
}

int vm_sim_rate(const vm_sim *s, double t, double *dx, char *err, size_t errlen)
{
    static const double still[VM_MAX_CHANNELS] = {0};
    return rate_at(s, s->x, t, 0.0, s->u, still, dx, err, errlen);
}

int vm_sim_step(vm_sim *s, double t, double h, char *err, size_t errlen)
{
    double vr[VM_MAX_CHANNELS], x[VM_MAX_STATES], y[VM_MAX_STATES];
    double k1[VM_MAX_STATES], k2[VM_MAX_STATES], k3[VM_MAX_STATES], k4[VM_MAX_STATES];
    const int n = s->n, nx = s->nx;
    const double want = ceil(h * s->cfg->substep_rate); /* simulator.substeps */
    int k, q, steps;
    double dt, tau = 0.0;
    if (!(want <= VM_MAX_SUBSTEPS)) {
        snprintf(err, errlen, "step size %.17g s needs %.0f Runge-Kutta substeps at the "
                 "vehicle's rate %.6g 1/s; at most %d are taken in one step (steps up to "
                 "%.6g s)", h, want, s->cfg->substep_rate, VM_MAX_SUBSTEPS,
                 VM_MAX_SUBSTEPS / s->cfg->substep_rate);
        return -2;
    }
    steps = want < 1 ? 1 : (int)want;
    dt = h / steps;
    for (k = 0; k < n; k++) {
        vr[k] = s->h_prev > 0 ? (s->u[k] - s->u_prev[k]) / s->h_prev : 0.0;
    }
    memcpy(x, s->x, sizeof(double) * (size_t)nx);
    /* simulator._rk4 */
    for (q = 0; q < steps; q++) {
        if (rate_at(s, x, t, tau, s->u, vr, k1, err, errlen) != 0) {
            return -1;
        }
        for (k = 0; k < nx; k++) {
            y[k] = x[k] + 0.5 * dt * k1[k];
        }
        if (rate_at(s, y, t, tau + 0.5 * dt, s->u, vr, k2, err, errlen) != 0) {
            return -1;
        }
        for (k = 0; k < nx; k++) {
            y[k] = x[k] + 0.5 * dt * k2[k];
        }
        if (rate_at(s, y, t, tau + 0.5 * dt, s->u, vr, k3, err, errlen) != 0) {
            return -1;
        }
        for (k = 0; k < nx; k++) {
            y[k] = x[k] + dt * k3[k];
        }
        if (rate_at(s, y, t, tau + dt, s->u, vr, k4, err, errlen) != 0) {
            return -1;
        }
        for (k = 0; k < nx; k++) {
            x[k] = x[k] + dt / 6 * (k1[k] + 2 * k2[k] + 2 * k3[k] + k4[k]);
        }
        tau += dt;
    }
    for (k = 0; k < nx; k++) {
        if (!isfinite(x[k])) {
            snprintf(err, errlen, "the vehicle state became non-finite");
            return -1;
        }
    }
    memcpy(s->x, x, sizeof(double) * (size_t)nx);
    memcpy(s->u_prev, s->u, sizeof(double) * (size_t)n);
    s->h_prev = h;
    s->t = t + h;
    return 0;
}

/* x, u, u_prev, h_prev, t, y0, y_off, started */
size_t vm_sim_state_size(const vm_sim *s) { return (size_t)(s->nx + 2 * s->n + 7); }

void vm_sim_get_state(const vm_sim *s, double *b)
{
    const size_t nx = (size_t)s->nx, n = (size_t)s->n;
    memcpy(b, s->x, sizeof(double) * nx);
    memcpy(b + nx, s->u, sizeof(double) * n);
    memcpy(b + nx + n, s->u_prev, sizeof(double) * n);
    b += nx + 2 * n;
    b[0] = s->h_prev;
    b[1] = s->t;
    b[2] = s->y0[0];
    b[3] = s->y0[1];
    b[4] = s->y_off[0];
    b[5] = s->y_off[1];
    b[6] = s->started;
}

void vm_sim_set_state(vm_sim *s, const double *b)
{
    const size_t nx = (size_t)s->nx, n = (size_t)s->n;
    memcpy(s->x, b, sizeof(double) * nx);
    memcpy(s->u, b + nx, sizeof(double) * n);
    memcpy(s->u_prev, b + nx + n, sizeof(double) * n);
    b += nx + 2 * n;
    s->h_prev = b[0];
    s->t = b[1];
    s->y0[0] = b[2];
    s->y0[1] = b[3];
    s->y_off[0] = b[4];
    s->y_off[1] = b[5];
    s->started = b[6] != 0.0;
}
