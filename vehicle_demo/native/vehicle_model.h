/* TwoAxleVehicle native runtime: the vehicle equations (no FMI here; see vehicle_fmi.c).
 *
 * A C transcription of vehicle_demo/vehicle.py (one rail), two_rail.py (both rails),
 * roughness.py (the profiles) and simulator.py (the step: rail displacement extrapolated
 * linearly over the step, classical Runge-Kutta in substeps), with the same operations in
 * the same order so that both runtimes give the same numbers; the two are tested equal.
 * The configuration is the sealed text file written by vehicle_demo/native_vehicle.py
 * (schema curvetrack-vehicle/3). SI units; vertical positive downward, lateral positive
 * outward.
 */
#ifndef VEHICLE_MODEL_H
#define VEHICLE_MODEL_H

#include <stddef.h>

#define VM_MAX_CHANNELS 8 /* 4 per rail */
#define VM_MAX_STATES 22  /* 14 on one rail, 22 on two */
/* A step h takes ceil(h rate) Runge-Kutta substeps (simulator.substeps): the rate is at
   most VM_MAX_SUBSTEP_RATE, so any step up to VM_MAX_SUBSTEPS / VM_MAX_SUBSTEP_RATE = 1 s
   runs; a longer one needing more substeps is refused (fmi2Discard). */
#define VM_MAX_SUBSTEP_RATE 1e6 /* 1/s */
#define VM_MAX_SUBSTEPS 1000000

typedef enum { VM_NONE, VM_SINUSOID, VM_DIPPED_JOINT, VM_TABLE } vm_profile_kind;

typedef struct {
    /* VehicleParams, in its field order */
    double sprung_mass, unsprung_mass, wheelbase, kz, cz, ky, cy, wheel_radius,
        rail_head_radius, E, nu, f22, k_lateral_contact;
    int rails;              /* 1 or 2 */
    double speed;           /* m/s */
    double lateral_load;    /* N: quasi-static lateral load per wheel (axle on two rails) */
    double rail_distance;   /* m */
    double h_cg;            /* m */
    double substep_rate;    /* 1/s: the fastest vehicle rate (fmu.substep_rate) */
    vm_profile_kind kind;
    double prof[3];         /* sinusoid: A, lambda; dipped joint: depth, length, position;
                               table: x0, dx */
    double *table;          /* table heights (m) */
    size_t n_table;         /* heights per row */
    size_t n_rows;          /* rows: 1 (both rails alike) or 2 (outer, inner) */
    unsigned long crc;      /* the configuration file's CRC-32 */
    /* derived, as the Python models compute them */
    double C_H, c_yc, a, W;
    double J, Ms, mw;                       /* one rail */
    double Mc, J2, Ixx, Iw, mw2, M_roll, dQ, d; /* two rails */
} vm_config;

int vm_config_load(const char *path, vm_config *cfg, char *err, size_t errlen);
void vm_config_free(vm_config *cfg);

typedef struct {
    const vm_config *cfg;
    int n;                       /* force channels: 4 per rail */
    int nx;                      /* states */
    double x[VM_MAX_STATES];
    double u[VM_MAX_CHANNELS];   /* rail displacements at the current point (m) */
    double u_prev[VM_MAX_CHANNELS];
    double h_prev;
    double t;
    double y0[2], y_off[2];
    int started;
} vm_sim;

void vm_sim_init(vm_sim *s, const vm_config *cfg);
/* Static equilibrium on the current rail displacements at t = 0; -1 with a message if the
   roughness cannot be evaluated. */
int vm_sim_start(vm_sim *s, char *err, size_t errlen);
/* Forces (n), dF/du (n), wheel displacements (n/2), roughness (n/2) at the current point. */
int vm_sim_outputs(const vm_sim *s, double *out, char *err, size_t errlen);
/* The state rate at time t for the current state and rail displacements (model exchange);
   -1 with a message if the roughness cannot be evaluated at t. */
int vm_sim_rate(const vm_sim *s, double t, double *dx, char *err, size_t errlen);
/* Advance from t by h; on failure a message and the state unchanged: -2 for a step needing
   more than VM_MAX_SUBSTEPS substeps (the host may retry shorter), -1 otherwise. */
int vm_sim_step(vm_sim *s, double t, double h, char *err, size_t errlen);

/* Serialised state: number of doubles, and copying in and out. */
size_t vm_sim_state_size(const vm_sim *s);
void vm_sim_get_state(const vm_sim *s, double *buf);
void vm_sim_set_state(vm_sim *s, const double *buf);

#endif
