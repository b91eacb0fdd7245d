/* What a model gives the shared FMI 2.0 plumbing (fmi2_plumbing.c).
 *
 * The plumbing owns the FMI side: instantiation and the resource location, the call
 * sequence (phases), the logger, time, FMU states and their serialisation, and the
 * refusal rules. A model (curvetrack_fmi.c for CurvedTrack, the vehicle demo's
 * vehicle_fmi.c for TwoAxleVehicle) owns its variables and equations and implements the
 * functions below. A model function that refuses a call returns fmi2Error or fmi2Discard
 * with a message in err (no "<model>:" prefix; the plumbing adds it) and changes nothing.
 */
#ifndef FMI2_MODEL_H
#define FMI2_MODEL_H

#include <stddef.h>

#include "fmi2Functions.h"

typedef enum { FM_INSTANTIATED, FM_INIT, FM_STEP, FM_EVENT, FM_CONT, FM_TERMINATED } fm_phase;

typedef struct fm_model fm_model; /* defined by each model */

/* The model's name in messages, the resource file it reads (under resources/) and whether
   it supports model exchange. */
extern const char FM_MODEL_NAME[];
extern const char FM_RESOURCE_FILE[];
extern const int FM_MODEL_EXCHANGE;

/* Load the resource file at path and check the GUID; NULL with a message in err. */
fm_model *fm_instantiate(const char *path, const char *guid, fmi2Type type, char *err,
                         size_t errlen);
void fm_free(fm_model *m);
/* fmi2Reset: the state right after fm_instantiate. */
void fm_reset(fm_model *m);

/* t: the time since fmi2SetupExperiment's start time (s). */
fmi2Status fm_get_real(fm_model *m, fm_phase ph, double t, const fmi2ValueReference vr[],
                       size_t n, fmi2Real value[], char *err, size_t errlen);
/* Check every value first; set none if one is refused. */
fmi2Status fm_set_real(fm_model *m, fm_phase ph, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[], char *err, size_t errlen);
fmi2Status fm_get_boolean(fm_model *m, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean value[], char *err, size_t errlen);
fmi2Status fm_set_boolean(fm_model *m, fm_phase ph, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean value[], char *err, size_t errlen);
/* Integer variables are calculated parameters: setting one is refused. */
fmi2Status fm_get_integer(fm_model *m, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer value[], char *err, size_t errlen);
fmi2Status fm_set_integer(fm_model *m, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer value[], char *err, size_t errlen);

/* fmi2ExitInitializationMode: the starting state from the inputs set so far. */
void fm_exit_initialization(fm_model *m);
/* The communication steps the plumbing accepts (s): below the minimum, force/h terms lose
   all precision; above the maximum, a step is a mistake (e.g. 1e150 s would overflow the
   steppers' coefficients), refused with fmi2Discard rather than poisoning the instance.
   Same limits as the pythonfmu runtime (fmu_src/protocol/guard.py). */
#define FM_MIN_STEP 1e-300
#define FM_MAX_STEP 1e3
/* Advance from t by h (in [FM_MIN_STEP, FM_MAX_STEP], t the current time: checked by the
   plumbing). */
fmi2Status fm_do_step(fm_model *m, double t, double h, char *err, size_t errlen);

/* fmi2GetDirectionalDerivative: dz = (d unknowns / d knowns) dv at the current point (t as
   for fm_get_real); a model without them (FM_DIRECTIONAL 0) refuses. */
extern const int FM_DIRECTIONAL;
fmi2Status fm_directional_derivative(fm_model *m, fm_phase ph, double t,
                                     const fmi2ValueReference unknown[], size_t n_unknown,
                                     const fmi2ValueReference known[], size_t n_known,
                                     const fmi2Real dv[], fmi2Real dz[], char *err,
                                     size_t errlen);

/* The complete model state as doubles, for FMU states. */
size_t fm_state_size(const fm_model *m);
void fm_get_state(const fm_model *m, double *buf);
void fm_set_state(fm_model *m, const double *buf);

/* Model exchange (only called when FM_MODEL_EXCHANGE is 1). */
size_t fm_n_states(const fm_model *m);
void fm_get_states(fm_model *m, fm_phase ph, double *x);
void fm_set_states(fm_model *m, const double *x);
/* The state derivatives at time t (as for fm_get_real); a refusal has a message in err. */
fmi2Status fm_derivatives(fm_model *m, fm_phase ph, double t, double *dx, char *err,
                          size_t errlen);
/* fmi2GetNominalsOfContinuousStates: the states' typical magnitudes. */
void fm_nominals(const fm_model *m, double *x);

#endif
