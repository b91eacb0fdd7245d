/* Value references of the CurvedTrack FMU, generated from its variable table
 * (fmu_src/track_variables.py) by fmu_src.variables.c_header.
 * Do not edit: change the table and run `make headers` (a test fails while this
 * file differs from the table).
 */
#ifndef CT_VR_H
#define CT_VR_H

/* The build's sizes. */
typedef struct {
    unsigned m; /* force channels, 2 per contact */
    unsigned n; /* contacts */
    unsigned r; /* 1 for rolling contacts, else 0 */
    unsigned n_track; /* numeric track records of the model file */
    unsigned n_x; /* continuous states (native model exchange) */
    unsigned n_s; /* changed support DOFs (rolling builds over changed supports) */
} ct_sizes;

/* force: Real input, m value(s) */
static inline unsigned ct_vr_force(const ct_sizes *s)
{
    (void)s;
    return 0u;
}
/* disp: Real output, m value(s) */
static inline unsigned ct_vr_disp(const ct_sizes *s)
{
    return ct_vr_force(s) + s->m;
}
/* vel: Real output, m value(s) */
static inline unsigned ct_vr_vel(const ct_sizes *s)
{
    return ct_vr_disp(s) + s->m;
}
/* compliance: Real output, m*m value(s) */
static inline unsigned ct_vr_compliance(const ct_sizes *s)
{
    return ct_vr_vel(s) + s->m;
}
/* travelled: Real output, r value(s) */
static inline unsigned ct_vr_travelled(const ct_sizes *s)
{
    return ct_vr_compliance(s) + (s->m*s->m);
}
/* support_force: Real output, n_s value(s) */
static inline unsigned ct_vr_support_force(const ct_sizes *s)
{
    return ct_vr_travelled(s) + s->r;
}
/* build: Real calculatedParameter, 2+n+r value(s) */
static inline unsigned ct_vr_build(const ct_sizes *s)
{
    return ct_vr_support_force(s) + s->n_s;
}
/* track: Real calculatedParameter, n_track value(s) */
static inline unsigned ct_vr_track(const ct_sizes *s)
{
    return ct_vr_build(s) + (2u+s->n+s->r);
}
/* start_in_equilibrium: Boolean parameter, 1 value(s) */
static inline unsigned ct_vr_start_in_equilibrium(const ct_sizes *s)
{
    return ct_vr_track(s) + s->n_track;
}
/* fit_order: Integer calculatedParameter, 1 value(s) */
static inline unsigned ct_vr_fit_order(const ct_sizes *s)
{
    return ct_vr_start_in_equilibrium(s) + 1u;
}
/* state: Real local, n_x value(s) */
static inline unsigned ct_vr_state(const ct_sizes *s)
{
    return ct_vr_fit_order(s) + 1u;
}
/* derivative: Real local, n_x value(s) */
static inline unsigned ct_vr_derivative(const ct_sizes *s)
{
    return ct_vr_state(s) + s->n_x;
}
/* One past the last value reference. */
static inline unsigned ct_vr_end(const ct_sizes *s)
{
    return ct_vr_derivative(s) + s->n_x;
}

#endif /* CT_VR_H */
