/* Fuzz harness of the CurvedTrack model-file reader: for every file named on the command
 * line, load it (ct_model_load) and, when it is accepted, build the track on it and take a
 * few steps of changing size (exact and derived discretisations), then use it as model
 * exchange does (the state basis: project, states in and out, derivatives, outputs), then
 * free everything. Built with AddressSanitizer and UBSan by
 * tests/test_parsers.py, which feeds it mutated model files with valid checksums: any
 * crash or sanitizer report fails the test. Prints one line per file: "ok" or the
 * reader's message. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "curvetrack_model.h"

int main(int argc, char **argv)
{
    int a, k;
    char err[1024];
    for (a = 1; a < argc; a++) {
        ct_model md;
        ct_track tr;
        double u[CT_MAX_CHANNELS], y[CT_MAX_CHANNELS], v[CT_MAX_CHANNELS];
        if (ct_model_load(argv[a], &md, err, sizeof err) != 0) {
            printf("refused %s\n", err);
            continue;
        }
        if (ct_track_init(&tr, &md) != 0) {
            printf("refused out of memory\n");
            ct_model_free(&md);
            continue;
        }
        for (k = 0; k < md.m; k++) {
            u[k] = 1e4 * (k + 1);
        }
        ct_track_reset(&tr, u);
        for (k = 0; k < 6; k++) {
            /* A fixed size, then sizes derived from it (one just beyond CT_STEP_RTOL: the
               series' first term only), a new exact size and one derived from that. */
            static const double scale[6] = {1.0, 1.0, 1.01, 1.0 + 3e-8, 1.3, 1.29};
            ct_track_set_input(&tr, u);
            ct_track_outputs(&tr, y, v);
            if (ct_track_step(&tr, 2e-5 * scale[k]) != 0) {
                break;
            }
        }
        {
            const int n = ct_track_n_states(&tr);
            double *x = malloc(sizeof(double) * (2 * (size_t)n + 1));
            if (x != NULL) {
                ct_track_me_project(&tr);
                ct_track_me_get_states(&tr, x);
                ct_track_me_set_states(&tr, x);
                ct_track_me_derivatives(&tr, x + n);
                ct_track_me_nominals(&tr, 1e4, x);
                ct_track_me_outputs(&tr, 1e-3, y, v);
                free(x);
            }
        }
        printf("ok\n");
        ct_track_free(&tr);
        ct_model_free(&md);
    }
    return 0;
}
