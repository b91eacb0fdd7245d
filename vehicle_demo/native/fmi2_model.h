/* The shared native FMU plumbing's fmi2_model.h, from fmu_src/native: this file lets the vehicle's
 * sources compile from their own folder. An FMU's sources/ folder holds the real header
 * (fmu_src.native_build copies the plumbing's headers there), not this one. */
#ifndef VEHICLE_FORWARD_FMI2_MODEL_H
#define VEHICLE_FORWARD_FMI2_MODEL_H
#include "../../fmu_src/native/fmi2_model.h"
#endif
