/* Fuzz harness of the TwoAxleVehicle configuration reader: for every file named on the
 * command line, load it (vm_config_load) and, when it is accepted, start the vehicle on a
 * flat rail and take a few steps, then free it. Built with AddressSanitizer and UBSan by
 * tests/test_parsers.py. Prints one line per file: "ok" or the reader's message. */
#include <stdio.h>
#include <string.h>

#include "vehicle_model.h"

int main(int argc, char **argv)
{
    int a, k;
    char err[1024];
    for (a = 1; a < argc; a++) {
        vm_config cfg;
        vm_sim sim;
        double out[4 * VM_MAX_CHANNELS];
        if (vm_config_load(argv[a], &cfg, err, sizeof err) != 0) {
            printf("refused %s\n", err);
            continue;
        }
        vm_sim_init(&sim, &cfg);
        if (vm_sim_start(&sim, err, sizeof err) == 0) {
            for (k = 0; k < 5; k++) {
                if (vm_sim_outputs(&sim, out, err, sizeof err) != 0 ||
                    vm_sim_step(&sim, k * 2e-5, 2e-5, err, sizeof err) != 0) {
                    break;
                }
            }
        }
        printf("ok\n");
        vm_config_free(&cfg);
    }
    return 0;
}
