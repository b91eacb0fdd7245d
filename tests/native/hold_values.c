/* The first-order hold's coefficients of the native runtime (fmu_src/native/curvetrack_hold.c)
 * for tests/test_hold.py, which checks them against exact rational arithmetic. Reads lines
 * from stdin and prints one line per input line (%.17g):
 *
 *   exact <pr> <pi> <h>
 *       -> Er Ei ar ai br bi  (ct_hold_exact: e^{ph}, alpha, beta)
 *   derive <K> <h0> <h> then K lines <pr> <pi> <E0r> <E0i> <A0r> <A0i> <B0r> <B0i>
 *       -> the last power, then K lines Er Ei ar ai br bi (ct_hold_series_last with the
 *          largest |p (h - h0)|, ct_hold_series_q, ct_hold_derived; A0 = alpha0 + beta0,
 *          B0 = beta0 h0, the anchor's values as given)
 *
 * Exit status 0, or 1 on malformed input. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "curvetrack_hold.h"

static int derive(int K, double h0, double h)
{
    double *v = calloc((size_t)K * 8, sizeof(double)), *out = calloc((size_t)K * 6, sizeof(double));
    double *c = calloc(2 * (size_t)(CT_TAYLOR_MAX + 1) * (size_t)K, sizeof(double));
    double *pr = calloc((size_t)K, sizeof(double)), *pi = calloc((size_t)K, sizeof(double));
    double *q = calloc(2 * (size_t)K, sizeof(double)), wa = 0.0;
    char *ok = calloc((size_t)K, 1);
    const double dl = h - h0;
    int k, j, last, rc = 1;
    if (!v || !out || !c || !pr || !pi || !q || !ok) {
        goto done;
    }
    for (k = 0; k < K; k++) {
        for (j = 0; j < 8; j++) {
            if (scanf("%lf", &v[j * K + k]) != 1) {
                goto done;
            }
        }
        pr[k] = v[k];
        pi[k] = v[K + k];
        wa = fmax(wa, hypot(pr[k], pi[k]) * fabs(dl));
    }
    ct_hold_series_table(pr, pi, K, c, ok);
    last = ct_hold_series_last(wa, fabs(dl) / fmin(h, h0));
    ct_hold_series_q(K, K, last, dl, c, q, q + K);
    ct_hold_derived(K, dl, h, pr, pi, q, q + K, v + 2 * K, v + 3 * K, v + 4 * K, v + 5 * K,
                    v + 6 * K, v + 7 * K, out, out + K, out + 4 * K, out + 5 * K, out + 2 * K,
                    out + 3 * K, NULL, NULL, NULL, NULL);
    printf("%d\n", last);
    for (k = 0; k < K; k++) {
        for (j = 0; j < 6; j++) {
            printf("%.17g%c", out[j * K + k], j < 5 ? ' ' : '\n');
        }
    }
    rc = 0;
done:
    free(v);
    free(out);
    free(c);
    free(pr);
    free(pi);
    free(q);
    free(ok);
    return rc;
}

int main(void)
{
    char what[16];
    while (scanf("%15s", what) == 1) {
        if (strcmp(what, "exact") == 0) {
            double pr, pi, h, E[2], a[2], b[2];
            if (scanf("%lf %lf %lf", &pr, &pi, &h) != 3) {
                return 1;
            }
            ct_hold_exact(&pr, &pi, 1, h, E, E + 1, a, a + 1, b, b + 1, NULL, NULL);
            printf("%.17g %.17g %.17g %.17g %.17g %.17g\n", E[0], E[1], a[0], a[1], b[0], b[1]);
        } else if (strcmp(what, "derive") == 0) {
            int K;
            double h0, h;
            if (scanf("%d %lf %lf", &K, &h0, &h) != 3 || K < 1 || derive(K, h0, h) != 0) {
                return 1;
            }
        } else {
            return 1;
        }
    }
    return 0;
}
