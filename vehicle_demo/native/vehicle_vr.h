/* Value references of the TwoAxleVehicle FMU, generated from its variable table
 * (vehicle_demo/vehicle_variables.py) by fmu_src.variables.c_header.
 * Do not edit: change the table and run `make headers` (a test fails while this
 * file differs from the table).
 */
#ifndef VM_VR_H
#define VM_VR_H

/* The build's sizes. */
typedef struct {
    unsigned n; /* channels: 4 per rail (vertical and lateral of two wheels) */
    unsigned n_x; /* continuous states (native model exchange): 14 on one rail, 22 on two */
} vm_sizes;

/* rail_disp: Real input, n value(s) */
static inline unsigned vm_vr_rail_disp(const vm_sizes *s)
{
    (void)s;
    return 0u;
}
/* force: Real output, n value(s) */
static inline unsigned vm_vr_force(const vm_sizes *s)
{
    return vm_vr_rail_disp(s) + s->n;
}
/* dforce: Real output, n value(s) */
static inline unsigned vm_vr_dforce(const vm_sizes *s)
{
    return vm_vr_force(s) + s->n;
}
/* wheel_disp: Real output, n/2 value(s) */
static inline unsigned vm_vr_wheel_disp(const vm_sizes *s)
{
    return vm_vr_dforce(s) + s->n;
}
/* roughness: Real output, n/2 value(s) */
static inline unsigned vm_vr_roughness(const vm_sizes *s)
{
    return vm_vr_wheel_disp(s) + (s->n/2u);
}
/* parameter: Real calculatedParameter, 3 value(s) */
static inline unsigned vm_vr_parameter(const vm_sizes *s)
{
    return vm_vr_roughness(s) + (s->n/2u);
}
/* state: Real local, n_x value(s) */
static inline unsigned vm_vr_state(const vm_sizes *s)
{
    return vm_vr_parameter(s) + 3u;
}
/* derivative: Real local, n_x value(s) */
static inline unsigned vm_vr_derivative(const vm_sizes *s)
{
    return vm_vr_state(s) + s->n_x;
}
/* One past the last value reference. */
static inline unsigned vm_vr_end(const vm_sizes *s)
{
    return vm_vr_derivative(s) + s->n_x;
}

#endif /* VM_VR_H */
