/* CurvedTrack native runtime: model file reader and the exact first-order-hold stepper.
 * See curvetrack_model.h. C99, no dependencies beyond libc and libm. */
#include "curvetrack_model.h"
#include "sealed_file.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ model file */

#define FAIL(...)                                  \
    do {                                           \
        snprintf(err, errlen, __VA_ARGS__);        \
        goto fail;                                 \
    } while (0)

static const char *const SCHEMAS[] = {"curvetrack-model/1", "curvetrack-model/2", NULL};

/* The model-exchange states of pole k: its rank (m without a state basis). */
static int rank_of(const ct_model *md, int k)
{
    return md->rank != NULL ? md->rank[k] : md->m;
}

/* Real continuous states of a pole set: 2 per complex pole, 1 per real pole, times its
   rank. */
static int count_states(const ct_model *md)
{
    int k, n = 0;
    for (k = 0; k < md->K; k++) {
        n += (md->pi[k] != 0.0 ? 2 : 1) * rank_of(md, k);
    }
    return n;
}

/* The state_basis record of the pole set g (after its poles): per pole a line with its
   rank r (0..m), then r rows of m complex numbers, orthonormal within 1e-9
   (BASIS_ORTHONORMAL in model_file.py) and real for a real pole. Returns 0, or -1 with
   the failing line's number in *bad_line (0: out of memory). */
static int read_basis(sf_reader *r, ct_model *g, int m, double *tmp, int *bad_line)
{
    const size_t mm = (size_t)m * (size_t)m;
    int k, j, c, i;
    *bad_line = 0;
    g->rank = calloc((size_t)g->K, sizeof(int));
    g->qr = calloc((size_t)g->K * mm, sizeof(double));
    g->qi = calloc((size_t)g->K * mm, sizeof(double));
    if (g->rank == NULL || g->qr == NULL || g->qi == NULL) {
        return -1;
    }
    for (k = 0; k < g->K; k++) {
        double *qr = g->qr + (size_t)k * mm, *qi = g->qi + (size_t)k * mm;
        char *line = sf_next_line(r);
        if (line == NULL || sf_numbers(line, tmp, 1) != 0 || !(tmp[0] >= 0 && tmp[0] <= m) ||
            tmp[0] != floor(tmp[0])) {
            *bad_line = r->line;
            return -1;
        }
        g->rank[k] = (int)tmp[0];
        for (j = 0; j < g->rank[k]; j++) {
            line = sf_next_line(r);
            if (line == NULL || sf_numbers(line, tmp, 2 * m) != 0) {
                *bad_line = r->line;
                return -1;
            }
            for (c = 0; c < m; c++) {
                qr[j * m + c] = tmp[2 * c];
                qi[j * m + c] = tmp[2 * c + 1];
                if (g->pi[k] == 0.0 && qi[j * m + c] != 0.0) {
                    *bad_line = r->line;
                    return -1;
                }
            }
        }
        for (i = 0; i < g->rank[k]; i++) { /* Q Q^H = I */
            for (j = 0; j < g->rank[k]; j++) {
                double sr = 0.0, si = 0.0;
                for (c = 0; c < m; c++) {
                    sr += qr[i * m + c] * qr[j * m + c] + qi[i * m + c] * qi[j * m + c];
                    si += qi[i * m + c] * qr[j * m + c] - qr[i * m + c] * qi[j * m + c];
                }
                if (!(fabs(sr - (i == j)) <= 1e-9 && fabs(si) <= 1e-9)) {
                    *bad_line = r->line;
                    return -1;
                }
            }
        }
    }
    return 0;
}

/* A new harmonic's pole set, appended to md; NULL when out of memory. */
static ct_model *add_harmonic(ct_model *md, int n)
{
    ct_model *h;
    int *ns;
    h = realloc(md->harmonics, sizeof(ct_model) * (size_t)(md->n_harmonics + 1));
    if (h == NULL) {
        return NULL;
    }
    md->harmonics = h;
    ns = realloc(md->harmonic_n, sizeof(int) * (size_t)(md->n_harmonics + 1));
    if (ns == NULL) {
        return NULL;
    }
    md->harmonic_n = ns;
    h = &md->harmonics[md->n_harmonics];
    memset(h, 0, sizeof *h);
    h->m = md->m;
    md->harmonic_n[md->n_harmonics++] = n;
    return h;
}

/* ---- the changed supports' block (fmu_src/track_runtime/model_file.supports_lines) */

static void free_pole_model(ct_model *g)
{
    if (g != NULL) {
        free(g->pr);
        free(g->pi);
        free(g->wr);
        free(g->wi);
        free(g->D);
        free(g);
    }
}

static void free_supports(ct_supports *sp)
{
    if (sp == NULL) {
        return;
    }
    free(sp->j);
    free(sp->kind);
    free(sp->sign);
    free(sp->a0);
    free(sp->a1);
    free(sp->na0);
    free(sp->na1);
    free(sp->pr);
    free(sp->pi);
    free(sp->Wr);
    free(sp->Wi);
    free_pole_model(sp->G);
    free_pole_model(sp->S);
    free_pole_model(sp->Snew);
    free(sp);
}

/* "poles K" then K lines "re im" into pr, pi (malloc'd, at least one element). */
static int read_pole_list(sf_reader *r, int *K, double **pr, double **pi)
{
    double t[2];
    char *line = sf_next_line(r);
    int k;
    if (line == NULL || !sf_starts(line, "poles")) {
        return -1;
    }
    *K = atoi(line + 6);
    if (*K < 0 || *K > 100000) {
        return -1;
    }
    *pr = malloc(sizeof(double) * (size_t)(*K + 1));
    *pi = malloc(sizeof(double) * (size_t)(*K + 1));
    if (*pr == NULL || *pi == NULL) {
        return -1;
    }
    for (k = 0; k < *K; k++) {
        line = sf_next_line(r);
        if (line == NULL || sf_numbers(line, t, 2) != 0 || !(t[0] < 0)) {
            return -1;
        }
        (*pr)[k] = t[0];
        (*pi)[k] = t[1];
    }
    return 0;
}

/* A pole set with n x n weights (and, when with_D, an n x n block of "re im" pairs of
   which the real parts are D); NULL on a malformed block or no memory. A set may have no
   poles (K = 0: no sleeper). */
static ct_model *read_pole_model(sf_reader *r, int n, int with_D, double *tmp)
{
    ct_model *g = calloc(1, sizeof *g);
    char *line;
    int k, i, j;
    if (g == NULL || read_pole_list(r, &g->K, &g->pr, &g->pi) != 0) {
        free_pole_model(g);
        return NULL;
    }
    g->m = n;
    line = sf_next_line(r);
    g->wr = calloc((size_t)(g->K + 1) * (size_t)n * (size_t)n, sizeof(double));
    g->wi = calloc((size_t)(g->K + 1) * (size_t)n * (size_t)n, sizeof(double));
    g->D = calloc((size_t)n * (size_t)n, sizeof(double));
    if (line == NULL || strcmp(line, "weights") != 0 || !g->wr || !g->wi || !g->D) {
        free_pole_model(g);
        return NULL;
    }
    for (k = 0; k < g->K; k++) {
        for (i = 0; i < n; i++) {
            line = sf_next_line(r);
            if (line == NULL || sf_numbers(line, tmp, 2 * n) != 0) {
                free_pole_model(g);
                return NULL;
            }
            for (j = 0; j < n; j++) {
                g->wr[((size_t)k * n + i) * n + j] = tmp[2 * j];
                g->wi[((size_t)k * n + i) * n + j] = tmp[2 * j + 1];
            }
        }
    }
    for (i = 0; with_D && i < n; i++) {
        line = sf_next_line(r);
        if (line == NULL || sf_numbers(line, tmp, 2 * n) != 0) {
            free_pole_model(g);
            return NULL;
        }
        for (j = 0; j < n; j++) {
            g->D[i * n + j] = tmp[2 * j];
        }
    }
    g->n_states = count_states(g);
    return g;
}

/* The public sign of a support DOF's force (fmu_src/track_runtime/local.FORCE_SIGN). */
static int support_sign(const char *name, double *sign)
{
    if (strcmp(name, "vertical") == 0 || strcmp(name, "twist") == 0 ||
        strcmp(name, "axial") == 0) {
        *sign = 1.0;
    } else if (strcmp(name, "lateral") == 0) {
        *sign = -1.0;
    } else {
        return -1;
    }
    return 0;
}

/* The block after its first record's text rest; NULL with nothing allocated on error. */
static ct_supports *read_supports(sf_reader *r, const char *rest)
{
    ct_supports *sp = calloc(1, sizeof *sp);
    double *tmp = NULL, v[4];
    char *line, name[16];
    int i, k, row, x, pos;
    if (sp == NULL ||
        sscanf(rest, "%d %d %d %n", &sp->n, &sp->kinds, &sp->X, &pos) != 3 ||
        sp->n < 1 || sp->n > CT_MAX_SUPPORT_DOFS || sp->kinds < 1 || sp->kinds > 4 ||
        sp->X < 2 || sp->X > 100000 ||
        sf_numbers((char *)rest + pos, v, 2) != 0 || !(v[1] > 0)) {
        goto bad;
    }
    sp->xi0 = v[0];
    sp->dxi = v[1];
    sp->j = calloc((size_t)sp->n, sizeof(int));
    sp->kind = calloc((size_t)sp->n, sizeof(int));
    sp->sign = calloc((size_t)sp->n, sizeof(double));
    sp->a0 = calloc((size_t)sp->n, sizeof(double));
    sp->a1 = calloc((size_t)sp->n, sizeof(double));
    sp->na0 = calloc((size_t)sp->n, sizeof(double));
    sp->na1 = calloc((size_t)sp->n, sizeof(double));
    tmp = malloc(sizeof(double) * (size_t)(2 * (sp->X > sp->n ? sp->X : sp->n)));
    if (!sp->j || !sp->kind || !sp->sign || !sp->a0 || !sp->a1 || !sp->na0 || !sp->na1 ||
        !tmp) {
        goto bad;
    }
    for (i = 0; i < sp->n; i++) {
        char *q;
        line = sf_next_line(r);
        if (line == NULL || !sf_starts(line, "support_channel") ||
            sscanf(line + 16, "%d %d %15s %n", &sp->j[i], &sp->kind[i], name, &pos) != 3 ||
            sp->kind[i] < 0 || sp->kind[i] >= sp->kinds ||
            support_sign(name, &sp->sign[i]) != 0) {
            goto bad;
        }
        q = line + 16 + pos;
        if (sf_numbers(q, v, 4) != 0) {
            goto bad;
        }
        sp->a0[i] = v[0];
        sp->a1[i] = v[1];
        sp->na0[i] = v[2];
        sp->na1[i] = v[3];
    }
    if (read_pole_list(r, &sp->K, &sp->pr, &sp->pi) != 0 || sp->K < 1) {
        goto bad;
    }
    {
        const size_t size = (size_t)sp->kinds * 2 * (size_t)sp->X * (size_t)sp->K;
        sp->Wr = malloc(sizeof(double) * size);
        sp->Wi = malloc(sizeof(double) * size);
        if (!sp->Wr || !sp->Wi) {
            goto bad;
        }
    }
    /* File order: pole k, kind, type, then a line of X pairs. */
    for (k = 0; k < sp->K; k++) {
        for (row = 0; row < 2 * sp->kinds; row++) {
            line = sf_next_line(r);
            if (line == NULL || sf_numbers(line, tmp, 2 * sp->X) != 0) {
                goto bad;
            }
            for (x = 0; x < sp->X; x++) {
                const size_t at = ((size_t)row * sp->X + x) * sp->K + k;
                sp->Wr[at] = tmp[2 * x];
                sp->Wi[at] = tmp[2 * x + 1];
            }
        }
    }
    sp->G = read_pole_model(r, sp->n, 1, tmp);
    if (sp->G == NULL || sp->G->K < 1) {
        goto bad;
    }
    sp->S = read_pole_model(r, sp->n, 0, tmp);
    sp->Snew = read_pole_model(r, sp->n, 0, tmp);
    if (sp->S == NULL || sp->Snew == NULL) {
        goto bad;
    }
    if (sp->S->K == 0) {
        free_pole_model(sp->S);
        sp->S = NULL;
    }
    if (sp->Snew->K == 0) {
        free_pole_model(sp->Snew);
        sp->Snew = NULL;
    }
    free(tmp);
    return sp;
bad:
    free(tmp);
    free_supports(sp);
    return NULL;
}

int ct_model_load(const char *path, ct_model *md, char *err, size_t errlen)
{
    char *line, *q;
    sf_reader r;
    ct_model *cur = md; /* the pole set the next poles/weights records belong to */
    int k, i, j, have_D = 0;
    double tmp[2 * CT_MAX_CHANNELS];

    memset(md, 0, sizeof *md);
    if (sf_open(&r, path, SCHEMAS, err, errlen) != 0) {
        return -1;
    }
    md->crc = r.crc;
    md->rolling = r.schema == 1;
    while ((line = sf_next_line(&r)) != NULL) {
        if (sf_starts(line, "channels")) {
            if (md->m != 0) {
                /* Every array is sized by the first one: a second would outgrow them. */
                FAIL("resource %s is invalid: a second channels record at line %d", path,
                     r.line);
            }
            md->m = atoi(line + 9);
            if (md->m < 2 || md->m > CT_MAX_CHANNELS || md->m % 2) {
                FAIL("resource %s is invalid: channels must be even, 2..%d, at line %d", path,
                     CT_MAX_CHANNELS, r.line);
            }
        } else if (sf_starts(line, "contacts")) {
            char *e;
            if (md->n_contacts != 0) {
                FAIL("resource %s is invalid: a second contacts record at line %d", path,
                     r.line);
            }
            q = line + 8;
            md->n_contacts = 0;
            for (;;) {
                double z = sf_strtod(q, &e);
                if (e == q) {
                    break;
                }
                if (md->n_contacts >= CT_MAX_CHANNELS / 2 || !isfinite(z)) {
                    FAIL("resource %s is invalid: bad contacts record at line %d", path, r.line);
                }
                md->contacts[md->n_contacts++] = z;
                q = e;
            }
        } else if (sf_starts(line, "radius_m")) {
            if (sf_numbers(line + 9, &md->radius, 1) != 0 || !(md->radius > 0)) {
                FAIL("resource %s is invalid: bad radius at line %d (a finite number > 0 m; "
                     "1e300 for a straight track)", path, r.line);
            }
        } else if (sf_starts(line, "fastener_spacing_m")) {
            if (sf_numbers(line + 19, &md->spacing, 1) != 0 || !(md->spacing > 0)) {
                FAIL("resource %s is invalid: bad fastener spacing at line %d (a finite "
                     "number > 0 m)", path, r.line);
            }
        } else if (sf_starts(line, "fit_order")) {
            md->fit_order = atoi(line + 10);
        } else if (sf_starts(line, "track")) {
            /* "track <field> <value>": the numeric, finite ones are the calculated
             * parameters track_<field>, in file order (fmu_src/model_file.track_parameters);
             * a text value (support) is for the record only. */
            char *value = strchr(line + 6, ' ');
            double v;
            if (value == NULL) {
                FAIL("resource %s is invalid: bad track record at line %d", path, r.line);
            }
            if (sf_numbers(value + 1, &v, 1) == 0) {
                if (md->n_track >= CT_MAX_TRACK) {
                    FAIL("resource %s is invalid: more than %d track records at line %d", path,
                         CT_MAX_TRACK, r.line);
                }
                md->track[md->n_track++] = v;
            }
        } else if (sf_starts(line, "support_change")) {
            /* "support_change <j> <field> <value>": the changed supports of the table the
             * model was fitted to, for the record (fmu_src/track_runtime/model_file.py); the
             * poles and weights already hold their effect. Checked for form only. */
            char *end;
            char *value;
            double v;
            (void)strtol(line + 15, &end, 10);
            value = (end == line + 15 || *end != ' ') ? NULL : strchr(end + 1, ' ');
            if (value == NULL || value == end + 1 || sf_numbers(value + 1, &v, 1) != 0) {
                FAIL("resource %s is invalid: bad support_change record at line %d", path,
                     r.line);
            }
        } else if (md->rolling && sf_starts(line, "speed_m_per_s")) {
            if (sf_numbers(line + 14, &md->speed, 1) != 0 || !(md->speed > 0)) {
                FAIL("resource %s is invalid: bad speed at line %d", path, r.line);
            }
        } else if (md->rolling && sf_starts(line, "changed_supports")) {
            if (md->sup != NULL || md->m == 0) {
                FAIL("resource %s is invalid: a second changed_supports block, or one before "
                     "channels, at line %d", path, r.line);
            }
            md->sup = read_supports(&r, line + 17);
            if (md->sup == NULL) {
                FAIL("resource %s is invalid: malformed changed_supports block near line %d "
                     "(at most %d changed support DOFs natively; finite numbers, stable poles)",
                     path, r.line, CT_MAX_SUPPORT_DOFS);
            }
        } else if (md->rolling && sf_starts(line, "harmonic")) {
            const int n = atoi(line + 9);
            if (n < 1 || md->m == 0 || md->K == 0) {
                FAIL("resource %s is invalid: bad harmonic record at line %d", path, r.line);
            }
            cur = add_harmonic(md, n);
            if (cur == NULL) {
                FAIL("out of memory reading %s", path);
            }
        } else if (md->rolling && sf_starts(line, "correction")) {
            const int n = atoi(line + 11);
            const size_t mm = (size_t)md->m * (size_t)md->m, at = (size_t)md->n_corrections;
            int *ns = realloc(md->correction_n, sizeof(int) * (at + 1));
            double *cr, *ci;
            if (ns == NULL) {
                FAIL("out of memory reading %s", path);
            }
            md->correction_n = ns;
            cr = realloc(md->cr, sizeof(double) * mm * (at + 1));
            if (cr == NULL) {
                FAIL("out of memory reading %s", path);
            }
            md->cr = cr;
            ci = realloc(md->ci, sizeof(double) * mm * (at + 1));
            if (ci == NULL) {
                FAIL("out of memory reading %s", path);
            }
            md->ci = ci;
            if (n < 0 || md->m == 0) {
                FAIL("resource %s is invalid: bad correction record at line %d", path, r.line);
            }
            md->correction_n[md->n_corrections++] = n;
            for (i = 0; i < md->m; i++) {
                line = sf_next_line(&r);
                if (line == NULL || sf_numbers(line, tmp, 2 * md->m) != 0) {
                    FAIL("resource %s is invalid: bad correction at line %d", path, r.line);
                }
                for (j = 0; j < md->m; j++) {
                    md->cr[at * mm + (size_t)(i * md->m + j)] = tmp[2 * j];
                    md->ci[at * mm + (size_t)(i * md->m + j)] = tmp[2 * j + 1];
                }
            }
        } else if (sf_starts(line, "poles")) {
            if (cur->pr != NULL) {
                FAIL("resource %s is invalid: a second poles record at line %d", path, r.line);
            }
            cur->K = atoi(line + 6);
            if (cur->K < 1 || cur->K > 100000 || md->m == 0) {
                FAIL("resource %s is invalid: bad poles record (line %d)", path, r.line);
            }
            cur->pr = malloc(sizeof(double) * (size_t)cur->K);
            cur->pi = malloc(sizeof(double) * (size_t)cur->K);
            if (cur->pr == NULL || cur->pi == NULL) {
                FAIL("out of memory reading %s", path);
            }
            for (k = 0; k < cur->K; k++) {
                line = sf_next_line(&r);
                if (line == NULL || sf_numbers(line, tmp, 2) != 0) {
                    FAIL("resource %s is invalid: bad pole at line %d", path, r.line);
                }
                if (!(tmp[0] < 0)) {
                    FAIL("resource %s is invalid: a pole with Re p >= 0 (unstable) at line %d",
                         path, r.line);
                }
                cur->pr[k] = tmp[0];
                cur->pi[k] = tmp[1];
            }
        } else if (sf_starts(line, "weights")) {
            size_t n;
            if (cur->K == 0 || cur->wr != NULL) {
                FAIL("resource %s is invalid: weights without their poles at line %d", path,
                     r.line);
            }
            n = (size_t)cur->K * (size_t)md->m * (size_t)md->m;
            cur->wr = malloc(sizeof(double) * n);
            cur->wi = malloc(sizeof(double) * n);
            if (cur->wr == NULL || cur->wi == NULL) {
                FAIL("out of memory reading %s", path);
            }
            for (k = 0; k < cur->K; k++) {
                for (i = 0; i < md->m; i++) {
                    line = sf_next_line(&r);
                    if (line == NULL || sf_numbers(line, tmp, 2 * md->m) != 0) {
                        FAIL("resource %s is invalid: bad weights at line %d", path, r.line);
                    }
                    for (j = 0; j < md->m; j++) {
                        cur->wr[((size_t)k * md->m + i) * md->m + j] = tmp[2 * j];
                        cur->wi[((size_t)k * md->m + i) * md->m + j] = tmp[2 * j + 1];
                    }
                }
            }
        } else if (sf_starts(line, "state_basis")) {
            int bad;
            if (cur->wr == NULL || cur->rank != NULL) {
                FAIL("resource %s is invalid: a state_basis record before its weights, or "
                     "twice, at line %d", path, r.line);
            }
            if (read_basis(&r, cur, md->m, tmp, &bad) != 0) {
                if (bad == 0) {
                    FAIL("out of memory reading %s", path);
                }
                FAIL("resource %s is invalid: bad state basis at line %d (per pole a rank "
                     "0..%d, then that many orthonormal rows of %d complex numbers, real "
                     "for a real pole)", path, bad, md->m, md->m);
            }
        } else if (cur == md && sf_starts(line, "feedthrough")) {
            if (md->m == 0 || have_D) {
                FAIL("resource %s is invalid: feedthrough before channels, or twice, at line %d",
                 path, r.line);
            }
            md->D = malloc(sizeof(double) * (size_t)(md->m * md->m));
            if (md->D == NULL) {
                FAIL("out of memory reading %s", path);
            }
            for (i = 0; i < md->m; i++) {
                line = sf_next_line(&r);
                if (line == NULL || sf_numbers(line, md->D + i * md->m, md->m) != 0) {
                    FAIL("resource %s is invalid: bad feedthrough at line %d", path, r.line);
                }
            }
            have_D = 1;
        } else {
            FAIL("resource %s is invalid: unknown record at line %d", path, r.line);
        }
    }
    if (md->wr == NULL || !have_D || 2 * md->n_contacts != md->m ||
        (md->rolling && !(md->speed > 0 && md->spacing > 0))) {
        FAIL("resource %s is invalid at its end: model arrays are incomplete or "
             "inconsistent", path);
    }
    md->n_states = count_states(md);
    for (k = 0; k < md->n_harmonics; k++) {
        ct_model *h = &md->harmonics[k];
        if (h->wr == NULL) {
            FAIL("resource %s is invalid at its end: harmonic %d has no weights", path,
                 md->harmonic_n[k]);
        }
        h->D = calloc((size_t)(md->m * md->m), sizeof(double));
        if (h->D == NULL) {
            FAIL("out of memory reading %s", path);
        }
        h->n_states = count_states(h);
    }
    sf_close(&r);
    return 0;
fail:
    sf_close(&r);
    ct_model_free(md);
    return -1;
}

void ct_model_free(ct_model *md)
{
    int k;
    for (k = 0; k < md->n_harmonics; k++) {
        ct_model_free(&md->harmonics[k]);
    }
    free(md->harmonics);
    free(md->harmonic_n);
    free(md->correction_n);
    free(md->cr);
    free(md->ci);
    md->correction_n = NULL;
    md->cr = md->ci = NULL;
    md->n_corrections = 0;
    free(md->pr);
    free(md->pi);
    free(md->wr);
    free(md->wi);
    free(md->D);
    free(md->rank);
    free(md->qr);
    free(md->qi);
    md->rank = NULL;
    md->qr = md->qi = NULL;
    md->harmonics = NULL;
    md->harmonic_n = NULL;
    md->n_harmonics = 0;
    free_supports(md->sup);
    md->sup = NULL;
    md->pr = md->pi = md->wr = md->wi = md->D = NULL;
}

/* ------------------------------------------------------------------ stepper */

static void basis_sync(ct_stepper *s);

static double *zeros(size_t n)
{
    return calloc(n ? n : 1, sizeof(double));
}

/* The state x changed: the cached output terms are stale. */
static void state_changed(ct_stepper *s)
{
    s->by_ok = 0;
    s->bv_ok = 0;
}

/* The weight of output row r (of R) for pole k and input j: W for the real parts (r < m),
   -iW for the imaginary parts (Im W x = Re(-iW x)), as (re, im). */
static void row_weight(const ct_model *md, int r, int k, int j, double *a, double *b)
{
    const int m = md->m, i = r % m;
    const size_t w = ((size_t)k * m + i) * m + j;
    if (r < m) {
        *a = md->wr[w];
        *b = md->wi[w];
    } else {
        *a = md->wi[w];
        *b = -md->wr[w];
    }
}

int ct_stepper_init(ct_stepper *s, const ct_model *md, int complex_output)
{
    const int m = md->m, K = md->K, R = complex_output ? 2 * m : m;
    const size_t Km = (size_t)K * m;
    int k, i, j;

    memset(s, 0, sizeof *s);
    s->model = md;
    s->R = R;
    s->xr = zeros(2 * Km);
    s->xi = s->xr ? s->xr + Km : NULL;
    if (md->rank != NULL) {
        s->zr = zeros(2 * Km);
        s->zi = s->zr ? s->zr + Km : NULL;
    }
    s->u = zeros((size_t)m);
    s->u_prev = zeros((size_t)m);
    s->Ay = zeros((size_t)R * 2 * Km);
    s->Av = zeros((size_t)R * 2 * Km);
    s->F0 = zeros((size_t)2 * R * m);
    s->Wsum = zeros((size_t)R * m);
    s->Wsum_me = zeros((size_t)R * m);
    s->bprev = zeros((size_t)2 * K);
    s->pbeta = zeros((size_t)2 * K);
    s->pabs = zeros((size_t)K);
    s->work = zeros((size_t)2 * K + 2 * (size_t)R * m);
    s->qc = zeros(2 * (size_t)(CT_TAYLOR_MAX + 1) * K);
    s->series_ok = malloc(K > 0 ? (size_t)K : 1);
    for (k = 0; s->pabs != NULL && k < K; k++) {
        s->pabs[k] = hypot(md->pr[k], md->pi[k]);
    }
    if (s->qc != NULL && s->series_ok != NULL) {
        ct_hold_series_table(md->pr, md->pi, K, s->qc, s->series_ok);
    }
    if (!s->xr || !s->u || !s->u_prev || !s->Ay || !s->Av || !s->F0 || !s->Wsum ||
        !s->Wsum_me || !s->bprev || !s->pbeta || !s->pabs || !s->work || !s->qc ||
        !s->series_ok || (md->rank != NULL && !s->zr)) {
        ct_stepper_free(s);
        return -1;
    }
    for (i = 0; i < R; i++) {
        for (k = 0; k < K; k++) {
            for (j = 0; j < m; j++) {
                const size_t x = (size_t)k * m + j;
                const double pr = md->pr[k], pi = md->pi[k];
                double wr, wi;
                double *ay = s->Ay + (size_t)i * 2 * Km, *av = s->Av + (size_t)i * 2 * Km;
                row_weight(md, i, k, j, &wr, &wi);
                ay[x] = wr;
                ay[Km + x] = -wi;
                av[x] = wr * pr - wi * pi;
                av[Km + x] = -(wr * pi + wi * pr);
                s->Wsum[i * m + j] += wr;
            }
        }
    }
    for (i = 0; i < R * m; i++) {
        s->F0[i] = i < m * m ? md->D[i] : 0.0; /* D is real */
        s->F0[R * m + i] = s->Wsum[i];
        s->Wsum_me[i] = s->Wsum[i];
    }
    if (md->rank != NULL) { /* Re (W_k P_k)[i][j], P_k = Q_k^H Q_k */
        memset(s->Wsum_me, 0, sizeof(double) * (size_t)R * m);
        for (i = 0; i < R; i++) {
            for (k = 0; k < K; k++) {
                const double *qr = md->qr + (size_t)k * m * m, *qi = md->qi + (size_t)k * m * m;
                int c, l;
                for (j = 0; j < m; j++) {
                    double acc = 0.0;
                    for (c = 0; c < m; c++) {
                        double wr, wi, pr = 0.0, pim = 0.0;
                        row_weight(md, i, k, c, &wr, &wi);
                        for (l = 0; l < md->rank[k]; l++) { /* P[c][j] = sum_l conj(q_lc) q_lj */
                            pr += qr[l * m + c] * qr[l * m + j] + qi[l * m + c] * qi[l * m + j];
                            pim += qr[l * m + c] * qi[l * m + j] - qi[l * m + c] * qr[l * m + j];
                        }
                        acc += wr * pr - wi * pim;
                    }
                    s->Wsum_me[i * m + j] += acc;
                }
            }
        }
    }
    ct_stepper_reset(s, NULL);
    return 0;
}

static void disc_free(ct_disc *d);

void ct_stepper_free(ct_stepper *s)
{
    int c;
    free(s->xr);
    free(s->zr);
    free(s->u);
    free(s->u_prev);
    free(s->Ay);
    free(s->Av);
    free(s->F0);
    free(s->Wsum);
    free(s->Wsum_me);
    free(s->bprev);
    free(s->pbeta);
    free(s->pabs);
    free(s->work);
    free(s->qc);
    free(s->series_ok);
    for (c = 0; c < s->n_derived; c++) {
        disc_free(&s->derived[c]);
    }
    for (c = 0; c < s->n_anchors; c++) {
        disc_free(&s->anchors[c]);
    }
    memset(s, 0, sizeof *s);
}

void ct_stepper_reset(ct_stepper *s, const double *u0)
{
    const ct_model *md = s->model;
    const int m = md->m;
    int k, j;
    for (j = 0; j < m; j++) {
        s->u[j] = u0 ? u0[j] : 0.0;
        s->u_prev[j] = s->u[j];
    }
    /* Equilibrium under constant u: x = -u / p. */
    for (k = 0; k < md->K; k++) {
        const double pr = md->pr[k], pi = md->pi[k], a = pr * pr + pi * pi;
        for (j = 0; j < m; j++) {
            s->xr[k * m + j] = -s->u[j] * pr / a;
            s->xi[k * m + j] = s->u[j] * pi / a;
        }
    }
    if (s->zr != NULL) {
        basis_sync(s);
    }
    s->h = 0.0;
    state_changed(s);
}

void ct_stepper_set_input(ct_stepper *s, const double *u)
{
    memcpy(s->u, u, sizeof(double) * (size_t)s->model->m);
}

/* Feedthrough of the input at the end of a step h with the poles' beta in d: per output
   row i, F_y[i][j] = Re sum_k W_k[i][j] beta_k + D and F_v[i][j] = Re sum_k W_k[i][j] p_k
   beta_k + Wsum + D/h, each sum taken over k in order, so that F does not depend on
   the layout of this loop. The rows of Ay hold Re W and -Im W of each (k, j), so the
   inner loop runs over contiguous channels. */
/* Row i of the feedthrough from its sums g = Re sum W beta and gv = Re sum W p beta:
   F_y = g + D and F_v = (gv + Wsum) + D/h (D is real: rows i < m only). */
static void store_feedthrough_row(const ct_stepper *s, ct_disc *d, double h, int i,
                                  const double *g, const double *gv)
{
    const ct_model *md = s->model;
    const int m = md->m, R = s->R;
    int j;
    for (j = 0; j < m; j++) {
        const double Dij = i < m ? md->D[i * m + j] : 0.0;
        d->F[i * m + j] = g[j] + Dij;
        d->F[R * m + i * m + j] = (gv[j] + s->Wsum[i * m + j]) + Dij / h;
    }
}

/* Row i of disc_feedthrough for m = 4 channels (two contacts, the common case): the same
   sums, in the same order, in eight scalar accumulators the compiler keeps in
   registers. */
static void feedthrough_row4(const ct_stepper *s, ct_disc *d, double h,
                             const double *restrict pb, int i)
{
    const int K = s->model->K;
    const size_t Km = (size_t)K * 4;
    const double *restrict ay = s->Ay + (size_t)i * 2 * Km;
    double g0 = 0.0, g1 = 0.0, g2 = 0.0, g3 = 0.0, v0 = 0.0, v1 = 0.0, v2 = 0.0, v3 = 0.0;
    int k;
    for (k = 0; k < K; k++) {
        const double br = d->br[k], bi = d->bi[k], pbr = pb[k], pbi = pb[K + k];
        const double *restrict wr = ay + (size_t)k * 4, *restrict nwi = ay + Km + (size_t)k * 4;
        g0 += wr[0] * br + nwi[0] * bi;
        g1 += wr[1] * br + nwi[1] * bi;
        g2 += wr[2] * br + nwi[2] * bi;
        g3 += wr[3] * br + nwi[3] * bi;
        v0 += wr[0] * pbr + nwi[0] * pbi;
        v1 += wr[1] * pbr + nwi[1] * pbi;
        v2 += wr[2] * pbr + nwi[2] * pbi;
        v3 += wr[3] * pbr + nwi[3] * pbi;
    }
    {
        const double g[4] = {g0, g1, g2, g3}, gv[4] = {v0, v1, v2, v3};
        store_feedthrough_row(s, d, h, i, g, gv);
    }
}

static void disc_feedthrough(const ct_stepper *s, ct_disc *d, double h)
{
    const ct_model *md = s->model;
    const int m = md->m, K = md->K, R = s->R;
    const size_t Km = (size_t)K * m;
    double *restrict pb = s->pbeta; /* p beta, re then im */
    int i, j, k;
    for (k = 0; k < K; k++) {
        pb[k] = md->pr[k] * d->br[k] - md->pi[k] * d->bi[k];
        pb[K + k] = md->pr[k] * d->bi[k] + md->pi[k] * d->br[k];
    }
    for (i = 0; m == 4 && i < R; i++) {
        feedthrough_row4(s, d, h, pb, i);
    }
    for (i = 0; m != 4 && i < R; i++) {
        const double *restrict ay = s->Ay + (size_t)i * 2 * Km;
        double g[CT_MAX_CHANNELS], gv[CT_MAX_CHANNELS];
        for (j = 0; j < m; j++) {
            g[j] = 0.0;
            gv[j] = 0.0;
        }
        for (k = 0; k < K; k++) {
            const double br = d->br[k], bi = d->bi[k], pbr = pb[k], pbi = pb[K + k];
            const double *restrict wr = ay + (size_t)k * m, *restrict nwi = ay + Km + (size_t)k * m;
            for (j = 0; j < m; j++) {
                g[j] += wr[j] * br + nwi[j] * bi;
                gv[j] += wr[j] * pbr + nwi[j] * pbi;
            }
        }
        store_feedthrough_row(s, d, h, i, g, gv);
    }
}

static void exact_coefficients(const ct_model *md, ct_disc *d, double h)
{
    ct_hold_exact(md->pr, md->pi, md->K, h, d->Er, d->Ei, d->ar, d->ai, d->br, d->bi,
                      d->a1r, d->a1i);
}

/* The anchor a's feedthrough moments (ct_disc.mom) up to index n (exclusive), over its
   derived poles, each sum taken over k in order. */
static int anchor_moments(const ct_stepper *s, ct_disc *a, int n)
{
    const ct_model *md = s->model;
    const int m = md->m, K = md->K, R = s->R, Rm = R * m;
    const size_t Km = (size_t)K * m;
    int e, k, i, j, c;
    if (a->mom == NULL) {
        a->mom = calloc((size_t)(CT_TAYLOR_MAX + 4) * Rm, sizeof(double));
        if (a->mom == NULL) {
            return -1;
        }
    }
    for (c = a->n_mom; c < n; c++) {
        double *restrict out = a->mom + (size_t)c * Rm;
        for (e = 0, k = 0; k < K; k++) {
            const double pr = md->pr[k] * a->h, pi = md->pi[k] * a->h;
            double cr, ci;
            if (e < a->n_exact && a->exact[e] == k) { /* computed exactly: not in the sums */
                e++;
                continue;
            }
            if (c == 0 || c == 2) { /* B0 = beta h, then p B0 */
                cr = a->bhr[k];
                ci = a->bhi[k];
            } else if (c == 1 || c == 3) { /* A0 = (e^{p h} - 1)/p, then p A0 */
                cr = a->a1r[k];
                ci = a->a1i[k];
            } else { /* E0 (p h)^(c - 4) */
                cr = a->Er[k];
                ci = a->Ei[k];
                for (j = 4; j < c; j++) {
                    const double tr = cr * pr - ci * pi;
                    ci = cr * pi + ci * pr;
                    cr = tr;
                }
            }
            if (c == 2 || c == 3) { /* times p (not p h) */
                const double tr = cr * md->pr[k] - ci * md->pi[k];
                ci = cr * md->pi[k] + ci * md->pr[k];
                cr = tr;
            }
            for (i = 0; i < R; i++) {
                const double *ay = s->Ay + (size_t)i * 2 * Km + (size_t)k * m;
                for (j = 0; j < m; j++) { /* Re W c: the rows hold Re W and -Im W */
                    out[i * m + j] += ay[j] * cr + ay[Km + j] * ci;
                }
            }
        }
    }
    if (n > a->n_mom) {
        a->n_mom = n;
    }
    return 0;
}

/* The feedthrough of size h derived from the anchor a with the series ending at w^last
   (derive): per output entry, beta h = B0 + A0 d + sum_{n=2}^{last} E0 p^(n-2) d^n / n!
   (d = h - h0) summed over the poles through the moments, and p beta h alike; then the
   exactly computed poles' terms. */
static int derived_feedthrough(ct_stepper *s, ct_disc *a, ct_disc *d, double h, int last)
{
    const ct_model *md = s->model;
    const int m = md->m, K = md->K, R = s->R, Rm = R * m;
    const size_t Km = (size_t)K * m;
    const double dl = h - a->h, r = dl / a->h, ih = 1.0 / h;
    double cy[CT_TAYLOR_MAX + 1], cv[CT_TAYLOR_MAX + 1], rn = 1.0;
    double *restrict gy = s->work + 2 * K, *restrict gv = gy + Rm;
    int n, i, j, e, o;
    if (anchor_moments(s, a, last + 4) != 0) {
        return -1;
    }
    for (n = 2; n <= last; n++) { /* r^(n-2) d^2 / n! and r^(n-1) d / n! */
        rn = n == 2 ? 1.0 : rn * r;
        cy[n] = rn * (dl * dl) * ct_inv_fact[n];
        cv[n] = rn * (r * dl) * ct_inv_fact[n];
    }
    ct_hold_moment_sums(last, cy, cv, a->mom, Rm, dl, ih, gy, gv);
    for (e = 0; e < a->n_exact; e++) {
        const int k = a->exact[e];
        const double br = d->br[k], bi = d->bi[k];
        const double pbr = md->pr[k] * br - md->pi[k] * bi;
        const double pbi = md->pr[k] * bi + md->pi[k] * br;
        for (i = 0; i < R; i++) {
            const double *ay = s->Ay + (size_t)i * 2 * Km + (size_t)k * m;
            for (j = 0; j < m; j++) {
                gy[i * m + j] += ay[j] * br + ay[Km + j] * bi;
                gv[i * m + j] += ay[j] * pbr + ay[Km + j] * pbi;
            }
        }
    }
    for (o = 0; o < Rm; o++) { /* as store_feedthrough_row, with D/h as D (1/h) */
        const double D = o < m * m ? md->D[o] : 0.0;
        d->F[o] = gy[o] + D;
        d->F[Rm + o] = (gv[o] + s->Wsum[o]) + D * ih;
    }
    return 0;
}

/* The last power of the series of the anchor's e-th stiff pole k = a->exact[e] (outside the
   common series' reach) for a size at d = h - h0, r = |d| / min(h, h0), or 0 when it is
   to be computed exactly. As ct_hold_series_last, with the pole's own |phi1(ph)| and |phi2(ph)|
   bounded below by their values at the anchor (a->xphi) less |w|/2 and |w|/6: for
   Re z <= 0, phi1(z) = int_0^1 e^{zt} dt and phi2(z) = int_0^1 (1 - t) e^{zt} dt, so
   |phi1'| <= 1/2 and |phi2'| <= 1/6. Unstable poles and |w| > 1 are computed exactly. */
static int stiff_last(const ct_stepper *s, const ct_disc *a, int e, double dl, double r)
{
    const int k = a->exact[e];
    const double wa = s->pabs[k] * fabs(dl);
    const double f1 = a->xphi[2 * e] - wa / 2, f2 = a->xphi[2 * e + 1] - wa / 6;
    double scale = wa * wa, wn = 2.0 * wa; /* 2 wa^(last-1) */
    int last = 2;
    if (!(s->model->pr[k] < 0.0) || !s->series_ok[k] || !(wa <= 1.0) || !(f1 > 0.0) ||
        !(f2 > 0.0)) {
        return 0;
    }
    scale = wa * r / f1 > scale ? wa * r / f1 : scale;
    scale = r * r / f2 > scale ? r * r / f2 : scale;
    while (last < CT_TAYLOR_MAX && wn * ct_inv_fact[last + 1] * scale > 0x1p-56) {
        wn *= wa;
        last++;
    }
    return wn * ct_inv_fact[last + 1] * scale <= 0x1p-56 ? last : 0;
}

/* The coefficients for step h from those of the anchor a (h0 = a->h), with
   w = p (h - h0) (ct_hold_derived), the series ending at ct_hold_series_last for all derived
   poles alike. Each of the anchor's stiff poles (a->exact) takes a series of its own
   (stiff_last) or is computed exactly. With pending, also the step's gamma into s->bprev.
   Returns the last power. */
static int derive(ct_stepper *s, const ct_disc *a, ct_disc *d, double h,
                  const ct_disc *pending)
{
    const ct_model *md = s->model;
    const int K = md->K;
    const double dl = h - a->h, wa = a->pser * fabs(dl / a->h);
    const double r = fabs(dl) / (h < a->h ? h : a->h);
    const int last = ct_hold_series_last(wa, r);
    const double *pbr = pending != NULL ? pending->br : NULL;
    const double *pbi = pending != NULL ? pending->bi : NULL;
    double *w = s->work, *gr = pending != NULL ? s->bprev : NULL;
    double *gi = gr != NULL ? gr + K : NULL;
    int k, e;
    ct_hold_series_q(K, K, last, dl, s->qc, w, w + K);
    ct_hold_derived(K, dl, h, md->pr, md->pi, w, w + K, a->Er, a->Ei, a->a1r, a->a1i, a->bhr,
                    a->bhi, d->Er, d->Ei, d->br, d->bi, d->ar, d->ai, pbr, pbi, gr, gi);
    for (e = 0; e < a->n_exact; e++) {
        const int own = stiff_last(s, a, e, dl, r);
        k = a->exact[e];
        if (own > 0) { /* its own series, the same functions for this one pole */
            double q[2];
            ct_hold_series_q(1, K, own, dl, s->qc + k, q, q + 1);
            ct_hold_derived(1, dl, h, md->pr + k, md->pi + k, q, q + 1, a->Er + k, a->Ei + k,
                            a->a1r + k, a->a1i + k, a->bhr + k, a->bhi + k, d->Er + k,
                            d->Ei + k, d->br + k, d->bi + k, d->ar + k, d->ai + k,
                            pbr != NULL ? pbr + k : NULL, pbi != NULL ? pbi + k : NULL,
                            gr != NULL ? gr + k : NULL, gi != NULL ? gi + k : NULL);
            continue;
        }
        ct_hold_exact(md->pr + k, md->pi + k, 1, h, d->Er + k, d->Ei + k, d->ar + k, d->ai + k,
                      d->br + k, d->bi + k, d->a1r + k, d->a1i + k);
        if (gr != NULL) {
            ct_hold_gamma(1, d->Er + k, d->Ei + k, d->ar + k, d->ai + k, pbr + k, pbi + k, gr + k,
                          gi + k);
        }
    }
    return last;
}

static void disc_free(ct_disc *d)
{
    free(d->Er);
    free(d->F);
    free(d->exact);
    free(d->xphi);
    free(d->mom);
    memset(d, 0, sizeof *d);
}

/* Buffers of a discretisation (an anchor: with its list of exact poles). */
static int disc_alloc(const ct_stepper *s, ct_disc *d, int anchor)
{
    const int K = s->model->K;
    memset(d, 0, sizeof *d);
    d->Er = malloc(sizeof(double) * (anchor ? 12 : 10) * (size_t)K);
    d->F = malloc(sizeof(double) * 2 * (size_t)s->R * s->model->m);
    d->exact = anchor ? malloc(sizeof(int) * (size_t)K) : NULL;
    d->xphi = anchor ? malloc(sizeof(double) * 2 * (size_t)K) : NULL;
    if (d->Er == NULL || d->F == NULL || (anchor && (d->exact == NULL || d->xphi == NULL))) {
        disc_free(d);
        return -1;
    }
    d->Ei = d->Er + K;
    d->ar = d->Er + 2 * K;
    d->ai = d->Er + 3 * K;
    d->br = d->Er + 4 * K;
    d->bi = d->Er + 5 * K;
    d->gr = d->Er + 6 * K;
    d->gi = d->Er + 7 * K;
    d->a1r = d->Er + 8 * K;
    d->a1i = d->Er + 9 * K;
    d->bhr = anchor ? d->Er + 10 * K : NULL;
    d->bhi = anchor ? d->Er + 11 * K : NULL;
    return 0;
}

/* A slot for a new anchor: a free one, else the least recently used (its buffers kept). */
static ct_disc *anchor_slot(ct_stepper *s)
{
    ct_disc *d;
    int c, old = 0;
    if (s->n_anchors < CT_CACHE) {
        d = &s->anchors[s->n_anchors];
        if (disc_alloc(s, d, 1) != 0) {
            return NULL;
        }
        s->n_anchors++;
        return d;
    }
    if (&s->anchors[old] == s->pend) {
        old = 1;
    }
    for (c = 0; c < CT_CACHE; c++) { /* least recently used, not the pending interval's */
        if (s->anchors[c].used < s->anchors[old].used && &s->anchors[c] != s->pend) {
            old = c;
        }
    }
    d = &s->anchors[old];
    d->n_mom = 0;
    if (d->mom != NULL) {
        memset(d->mom, 0, sizeof(double) * (size_t)(CT_TAYLOR_MAX + 4) * s->R * s->model->m);
    }
    return d;
}

/* A slot for a derived size: a free one, else the oldest (its buffers reused, so that a
   host that changes the step at every call allocates nothing). */
static ct_disc *derived_slot(ct_stepper *s)
{
    ct_disc *d;
    if (s->n_derived < CT_DERIVED) {
        d = &s->derived[s->n_derived];
        if (disc_alloc(s, d, 0) != 0) {
            return NULL;
        }
        s->n_derived++;
        return d;
    }
    if (&s->derived[s->next_slot] == s->pend) { /* not the pending interval's */
        s->next_slot = (s->next_slot + 1) % CT_DERIVED;
    }
    d = &s->derived[s->next_slot];
    s->next_slot = (s->next_slot + 1) % CT_DERIVED;
    return d;
}

/* d->h = h, and its copy in the stepper's list of kept sizes (searched at every step). */
static void set_size(ct_stepper *s, ct_disc *d, double h)
{
    d->h = h;
    if (d >= s->anchors && d < s->anchors + CT_CACHE) {
        const int slot = (int)(d - s->anchors);
        int i, j = 0;
        s->anchor_h[slot] = h;
        for (i = 0; i < s->n_ordered; i++) { /* out of the order at its old size */
            if (s->order[i] != slot) {
                s->order[j++] = s->order[i];
            }
        }
        s->n_ordered = j;
        if (h > 0.0) { /* in at its new one */
            for (i = s->n_ordered; i > 0 && s->anchor_h[s->order[i - 1]] > h; i--) {
                s->order[i] = s->order[i - 1];
            }
            s->order[i] = slot;
            s->n_ordered++;
        }
    } else {
        s->derived_h[d - s->derived] = h;
    }
}

/* The kept discretisation nearest to h within tol h (tol 0: of h itself), or NULL; and
   in *near the anchor nearest to h within its reach (CT_ANCHOR_RHO), or NULL. */
static ct_disc *nearest_kept(ct_stepper *s, double h, double tol, ct_disc **near)
{
    ct_disc *best = NULL;
    double dist = tol * h, reach = 0.0;
    int c, lo = 0, hi = s->n_ordered;
    *near = NULL;
    while (lo < hi) { /* the first anchor in the order of sizes at or above h */
        const int mid = (lo + hi) / 2;
        if (s->anchor_h[s->order[mid]] < h) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    /* Of the anchors, the nearest to h and the nearest within reach are among the two
       around it: one farther on the same side is farther by more than its reach grows. */
    for (c = lo - 1; c <= lo; c++) {
        const int slot = c >= 0 && c < s->n_ordered ? s->order[c] : -1;
        const double e = slot >= 0 ? fabs(s->anchor_h[slot] - h) : 0.0;
        if (slot < 0) {
            continue;
        }
        if (e <= dist) {
            best = &s->anchors[slot];
            dist = e;
        }
        if (e <= CT_ANCHOR_RHO * s->anchor_h[slot] && (*near == NULL || e < reach)) {
            *near = &s->anchors[slot];
            reach = e;
        }
    }
    for (c = 0; c < s->n_derived; c++) {
        const double e = fabs(s->derived_h[c] - h);
        if (e <= dist) {
            best = &s->derived[c];
            dist = e;
        }
    }
    if (best != NULL) {
        best->used = ++s->clock;
    }
    return best;
}

/* A new discretisation of h (no kept one): derived from a, the nearest anchor within its
   reach, else (a NULL) computed exactly as a new anchor. Derived after the pending
   interval pending (not NULL), it also leaves gamma of the step in s->bprev and sets
   *fused. NULL on no memory. */
static ct_disc *new_discretisation(ct_stepper *s, double h, ct_disc *a,
                                   const ct_disc *pending, int *fused)
{
    const ct_model *md = s->model;
    const int K = md->K;
    ct_disc *d;
    int k;

    s->clock++;
    if (a != NULL) {
        int last;
        d = derived_slot(s);
        if (d == NULL) {
            return NULL;
        }
        set_size(s, d, h);
        a->used = s->clock;
        last = derive(s, a, d, h, pending);
        *fused = pending != NULL;
        if (derived_feedthrough(s, a, d, h, last) != 0) {
            set_size(s, d, 0.0);
            return NULL;
        }
    } else {
        d = anchor_slot(s);
        if (d == NULL) {
            return NULL;
        }
        set_size(s, d, h);
        d->used = s->clock;
        d->n_exact = 0;
        d->pser = 0.0;
        for (k = 0; k < K; k++) {
            const double ph = s->pabs[k] * h;
            if (ph * CT_ANCHOR_RHO > CT_DERIVE_W || !s->series_ok[k]) {
                d->exact[d->n_exact++] = k;
            } else if (ph > d->pser) {
                d->pser = ph;
            }
        }
        exact_coefficients(md, d, h);
        for (k = 0; k < K; k++) {
            d->bhr[k] = d->br[k] * h;
            d->bhi[k] = d->bi[k] * h;
        }
        for (k = 0; k < d->n_exact; k++) { /* |phi1(ph)|, |phi2(ph)| (stiff_last) */
            const int j = d->exact[k];
            d->xphi[2 * k] = hypot(d->a1r[j], d->a1i[j]) / h;
            d->xphi[2 * k + 1] = hypot(d->bhr[j], d->bhi[j]) / (h * h);
        }
    }
    d->g_ok = 0;
    if (a == NULL) {
        disc_feedthrough(s, d, h);
    }
    return d;
}

/* The discretisation of a step h within tol h of a kept size (that size's), else of h
   (new; see new_discretisation for pending and *fused, which may be NULL): the pending
   interval's without a search (it is looked up two or three times a step). NULL on no
   memory. */
static ct_disc *lookup(ct_stepper *s, double h, double tol, const ct_disc *pending,
                       int *fused)
{
    ct_disc *d = s->pend, *a;
    int unused = 0;
    if (d != NULL && d->h == h) {
        d->used = ++s->clock;
        return d;
    }
    d = nearest_kept(s, h, tol, &a);
    return d != NULL ? d : new_discretisation(s, h, a, pending, fused ? fused : &unused);
}

static const double *feedthrough(ct_stepper *s)
{
    ct_disc *d;
    if (s->h <= 0.0) {
        return s->F0;
    }
    d = lookup(s, s->h, 0.0, NULL, NULL);
    return d ? d->F : s->F0;
}

/* Eight partial sums: independent chains the CPU can overlap (the sum is not reordered
   within a chain, so the result does not depend on the compiler's flags). */
static double dot(const double *restrict a, const double *restrict b, size_t n)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0, s4 = 0.0, s5 = 0.0, s6 = 0.0, s7 = 0.0;
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
        s0 += a[i] * b[i];
        s1 += a[i + 1] * b[i + 1];
        s2 += a[i + 2] * b[i + 2];
        s3 += a[i + 3] * b[i + 3];
        s4 += a[i + 4] * b[i + 4];
        s5 += a[i + 5] * b[i + 5];
        s6 += a[i + 6] * b[i + 6];
        s7 += a[i + 7] * b[i + 7];
    }
    for (; i < n; i++) {
        s0 += a[i] * b[i];
    }
    return ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7));
}

/* out[i] = A[i] . x for the m rows of A (each n long). */
static void rows_times(const double *A, const double *x, size_t n, int m, double *out)
{
    int i;
    for (i = 0; i < m; i++) {
        out[i] = dot(A + (size_t)i * n, x, n);
    }
}

void ct_stepper_outputs(ct_stepper *s, double *y, double *v)
{
    const ct_model *md = s->model;
    const int m = md->m, R = s->R;
    const size_t n = 2 * (size_t)md->K * m;
    const double *F = feedthrough(s);
    int i, j;
    if (y && !s->by_ok) {
        rows_times(s->Ay, s->xr, n, R, s->by);
        s->by_ok = 1;
    }
    if (v && !s->bv_ok) {
        rows_times(s->Av, s->xr, n, R, s->bv);
        if (s->h > 0.0) {
            for (i = 0; i < m; i++) { /* D is real: the real rows only */
                for (j = 0; j < m; j++) {
                    s->bv[i] -= md->D[i * m + j] / s->h * s->u_prev[j];
                }
            }
        }
        s->bv_ok = 1;
    }
    for (i = 0; i < R; i++) {
        if (y) {
            double acc = s->by[i];
            for (j = 0; j < m; j++) {
                acc += F[i * m + j] * s->u[j];
            }
            y[i] = acc;
        }
        if (v) {
            double acc = s->bv[i];
            for (j = 0; j < m; j++) {
                acc += F[R * m + i * m + j] * s->u[j];
            }
            v[i] = acc;
        }
    }
}

void ct_stepper_compliance(ct_stepper *s, double *C)
{
    memcpy(C, feedthrough(s), sizeof(double) * (size_t)(s->R * s->model->m));
}

/* x_k <- E_k x_k + gamma_k u for m = 4 channels (two contacts, the common case): the
   same arithmetic as the general loop in ct_stepper_step, written out so that the
   compiler can pair the channels in vector registers. */
static void advance4(double *restrict xr, double *restrict xi, const double *restrict Er,
                     const double *restrict Ei, const double *restrict gr,
                     const double *restrict gi, const double *restrict u, int K)
{
    const double u0 = u[0], u1 = u[1], u2 = u[2], u3 = u[3];
    int k;
    for (k = 0; k < K; k++) {
        const double er = Er[k], ei = Ei[k], g_r = gr[k], g_i = gi[k];
        double *restrict r = xr + 4 * k, *restrict q = xi + 4 * k;
        const double a0 = r[0], a1 = r[1], a2 = r[2], a3 = r[3];
        const double b0 = q[0], b1 = q[1], b2 = q[2], b3 = q[3];
        r[0] = (er * a0 - ei * b0) + g_r * u0;
        r[1] = (er * a1 - ei * b1) + g_r * u1;
        r[2] = (er * a2 - ei * b2) + g_r * u2;
        r[3] = (er * a3 - ei * b3) + g_r * u3;
        q[0] = (er * b0 + ei * a0) + g_i * u0;
        q[1] = (er * b1 + ei * a1) + g_i * u1;
        q[2] = (er * b2 + ei * a2) + g_i * u2;
        q[3] = (er * b3 + ei * a3) + g_i * u3;
    }
}

int ct_stepper_step(ct_stepper *s, double h)
{
    const ct_model *md = s->model;
    const int m = md->m, K = md->K;
    const double *gr, *gi; /* gamma = alpha(h) + E(h) beta(pending), K each */
    ct_disc *dp = NULL, *d;
    int k, j, fused = 0;

    if (s->h > 0.0) { /* the pending interval's, kept as s->pend: no new slot takes it */
        dp = lookup(s, s->h, 0.0, NULL, NULL);
        if (dp == NULL) {
            return -1;
        }
        s->pend = dp;
    }
    /* A step within CT_STEP_RTOL of a kept size is that size (stepper.Stepper._kept_step). */
    d = lookup(s, h, CT_STEP_RTOL, dp, &fused);
    if (d == NULL) {
        return -1;
    }
    h = d->h;
    if (s->h == h) {
        if (!d->g_ok) {
            ct_hold_gamma(K, d->Er, d->Ei, d->ar, d->ai, d->br, d->bi, d->gr, d->gi);
            d->g_ok = 1;
        }
        gr = d->gr;
        gi = d->gi;
    } else if (dp != NULL) { /* after a pending interval of another size */
        if (!fused) { /* else derived with this step's gamma */
            ct_hold_gamma(K, d->Er, d->Ei, d->ar, d->ai, dp->br, dp->bi, s->bprev, s->bprev + K);
        }
        gr = s->bprev;
        gi = s->bprev + K;
    } else {
        gr = d->ar;
        gi = d->ai;
    }
    if (m == 4) {
        advance4(s->xr, s->xi, d->Er, d->Ei, gr, gi, s->u, K);
    } else {
        /* Local restrict pointers: the state is written while E, gamma and u are read. */
        double *restrict xr = s->xr, *restrict xi = s->xi;
        const double *restrict u = s->u;
        for (k = 0; k < K; k++) {
            const double er = d->Er[k], ei = d->Ei[k], g_r = gr[k], g_i = gi[k];
            for (j = 0; j < m; j++) {
                const double a = xr[k * m + j], b = xi[k * m + j];
                xr[k * m + j] = (er * a - ei * b) + g_r * u[j];
                xi[k * m + j] = (er * b + ei * a) + g_i * u[j];
            }
        }
    }
    memcpy(s->u_prev, s->u, sizeof(double) * (size_t)m);
    s->h = h;
    s->pend = d;
    state_changed(s);
    return 0;
}

/* ------------------------------------------------------------------ model exchange */

/* z_k = Q_k x_k for every pole (a state basis only). */
static void basis_sync(ct_stepper *s)
{
    const ct_model *md = s->model;
    const int m = md->m;
    int k, j, c;
    for (k = 0; k < md->K; k++) {
        const double *qr = md->qr + (size_t)k * m * m, *qi = md->qi + (size_t)k * m * m;
        const double *xr = s->xr + (size_t)k * m, *xi = s->xi + (size_t)k * m;
        for (j = 0; j < md->rank[k]; j++) {
            double ar = 0.0, ai = 0.0;
            for (c = 0; c < m; c++) {
                ar += qr[j * m + c] * xr[c] - qi[j * m + c] * xi[c];
                ai += qr[j * m + c] * xi[c] + qi[j * m + c] * xr[c];
            }
            s->zr[k * m + j] = ar;
            s->zi[k * m + j] = ai;
        }
    }
}

/* x_k = Q_k^H z_k for every pole (a state basis only). */
static void basis_expand(ct_stepper *s)
{
    const ct_model *md = s->model;
    const int m = md->m;
    int k, j, c;
    for (k = 0; k < md->K; k++) {
        const double *qr = md->qr + (size_t)k * m * m, *qi = md->qi + (size_t)k * m * m;
        const double *zr = s->zr + (size_t)k * m, *zi = s->zi + (size_t)k * m;
        for (c = 0; c < m; c++) {
            double ar = 0.0, ai = 0.0;
            for (j = 0; j < md->rank[k]; j++) {
                ar += qr[j * m + c] * zr[j] + qi[j * m + c] * zi[j];
                ai += qr[j * m + c] * zi[j] - qi[j * m + c] * zr[j];
            }
            s->xr[k * m + c] = ar;
            s->xi[k * m + c] = ai;
        }
    }
}

void ct_me_project(ct_stepper *s)
{
    if (s->model->rank != NULL) {
        basis_sync(s);
        basis_expand(s);
        state_changed(s);
    }
}

/* The model-exchange states: z with a state basis, else x. */
static const double *me_re(const ct_stepper *s) { return s->zr != NULL ? s->zr : s->xr; }
static const double *me_im(const ct_stepper *s) { return s->zr != NULL ? s->zi : s->xi; }

void ct_me_get_states(const ct_stepper *s, double *x)
{
    const ct_model *md = s->model;
    const double *zr = me_re(s), *zi = me_im(s);
    int k, j, n = 0;
    for (k = 0; k < md->K; k++) {
        for (j = 0; j < rank_of(md, k); j++) {
            x[n++] = zr[k * md->m + j];
            if (md->pi[k] != 0.0) {
                x[n++] = zi[k * md->m + j];
            }
        }
    }
}

void ct_me_set_states(ct_stepper *s, const double *x)
{
    const ct_model *md = s->model;
    double *zr = s->zr != NULL ? s->zr : s->xr, *zi = s->zr != NULL ? s->zi : s->xi;
    int k, j, n = 0;
    for (k = 0; k < md->K; k++) {
        for (j = 0; j < rank_of(md, k); j++) {
            zr[k * md->m + j] = x[n++];
            zi[k * md->m + j] = md->pi[k] != 0.0 ? x[n++] : 0.0;
        }
    }
    if (s->zr != NULL) {
        basis_expand(s);
    }
    state_changed(s);
}

void ct_me_derivatives(const ct_stepper *s, double *dx)
{
    /* dz/dt = p z + Q u (z = x and Q = I without a state basis) */
    const ct_model *md = s->model;
    const int m = md->m;
    const double *zr = me_re(s), *zi = me_im(s);
    int k, j, c, n = 0;
    for (k = 0; k < md->K; k++) {
        const double pr = md->pr[k], pi = md->pi[k];
        for (j = 0; j < rank_of(md, k); j++) {
            const double a = zr[k * m + j], b = zi[k * m + j];
            double gr = 0.0, gi = 0.0;
            if (md->rank != NULL) {
                const double *qr = md->qr + ((size_t)k * m + j) * m;
                const double *qi = md->qi + ((size_t)k * m + j) * m;
                for (c = 0; c < m; c++) {
                    gr += qr[c] * s->u[c];
                    gi += qi[c] * s->u[c];
                }
            } else {
                gr = s->u[j];
            }
            dx[n++] = pr * a - pi * b + gr;
            if (pi != 0.0) {
                dx[n++] = pr * b + pi * a + gi;
            }
        }
    }
}

void ct_me_outputs(const ct_stepper *s, double *y, double *v)
{
    /* y = sum W x + D u;  v = sum W (p x + u), R rows (the D du/dt term is not available in
       model exchange; the fits of curvetrack have D = 0). */
    const ct_model *md = s->model;
    const int m = md->m, R = s->R;
    const size_t n = 2 * (size_t)md->K * m;
    int i, j;
    if (y) {
        rows_times(s->Ay, s->xr, n, R, y);
        for (i = 0; i < m; i++) {
            for (j = 0; j < m; j++) {
                y[i] += md->D[i * m + j] * s->u[j];
            }
        }
    }
    if (v) {
        rows_times(s->Av, s->xr, n, R, v);
        for (i = 0; i < R; i++) {
            for (j = 0; j < m; j++) {
                v[i] += s->Wsum_me[i * m + j] * s->u[j];
            }
        }
    }
}

/* ------------------------------------------------------------------ state */

/* x, u, u_prev, h, then (a state basis) z. */
size_t ct_stepper_state_size(const ct_stepper *s)
{
    const size_t n = 2 * (size_t)s->model->K * s->model->m;
    return n + 2 * (size_t)s->model->m + 1 + (s->zr != NULL ? n : 0);
}

void ct_stepper_get_state(const ct_stepper *s, double *buf)
{
    const size_t n = 2 * (size_t)s->model->K * s->model->m, m = (size_t)s->model->m;
    memcpy(buf, s->xr, sizeof(double) * n);
    memcpy(buf + n, s->u, sizeof(double) * m);
    memcpy(buf + n + m, s->u_prev, sizeof(double) * m);
    buf[n + 2 * m] = s->h;
    if (s->zr != NULL) {
        memcpy(buf + n + 2 * m + 1, s->zr, sizeof(double) * n);
    }
}

void ct_stepper_set_state(ct_stepper *s, const double *buf)
{
    const size_t n = 2 * (size_t)s->model->K * s->model->m, m = (size_t)s->model->m;
    memcpy(s->xr, buf, sizeof(double) * n);
    memcpy(s->u, buf + n, sizeof(double) * m);
    memcpy(s->u_prev, buf + n + m, sizeof(double) * m);
    s->h = buf[n + 2 * m];
    if (s->zr != NULL) {
        memcpy(s->zr, buf + n + 2 * m + 1, sizeof(double) * n);
    }
    state_changed(s);
}

/* ------------------------------------------------------------------ changed supports */
/* fmu_src/track_runtime/local.py, the same model (the Python runtime arranges it as a
   few stacked products; here it is loops): the modal states contacts -> supports (A) and
   supports -> contacts (C) with per-pole inputs linear over a step, the fixed <-> fixed
   receptance G and the sleeper poles S as steppers, the loop
   f = -(a0 + S) u_D - a1 du_D/dt solved at every point. Complex numbers as (re, im)
   pairs of arrays. */

static void sup_run_free(ct_sup_run *q)
{
    if (q == NULL) {
        return;
    }
    free(q->Ar);
    free(q->Rr);
    free(q->f0);
    ct_stepper_free(&q->G);
    ct_stepper_free(&q->S);
    ct_stepper_free(&q->Snew);
    free(q);
}

static ct_sup_run *sup_run_new(const ct_supports *sp, int m)
{
    const int n = sp->n, K = sp->K;
    const size_t Kn = (size_t)K * n, nmK = (size_t)n * m * K, nm = (size_t)n * m;
    ct_sup_run *q = calloc(1, sizeof *q);
    if (q == NULL) {
        return NULL;
    }
    q->sp = sp;
    q->m = m;
    q->Ar = zeros(4 * Kn + 8 * (size_t)K);
    q->Rr = zeros(4 * nmK);
    /* f0 Phi uD0 MuD vD0 MvD uC0 MC vC0 MvC dC f uD vD uC vC work */
    q->f0 = zeros((size_t)n * 6 + 4 * nm + 2 * (size_t)m + 2 * nm + (size_t)m * m +
                  (size_t)n * 3 + 2 * (size_t)m + (size_t)n * n + (size_t)n * (1 + m));
    if (q->Ar == NULL || q->Rr == NULL || q->f0 == NULL) {
        sup_run_free(q);
        return NULL;
    }
    q->Ai = q->Ar + Kn;
    q->Cr = q->Ai + Kn;
    q->Ci = q->Cr + Kn;
    q->br = q->Ci + Kn;
    q->bi = q->br + K;
    q->cEr = q->bi + K;
    q->cEi = q->cEr + K;
    q->calr = q->cEi + K;
    q->cali = q->calr + K;
    q->cbr = q->cali + K;
    q->cbi = q->cbr + K;
    q->disc_h = 0.0; /* no step kept */
    q->Ri = q->Rr + nmK;
    q->dRr = q->Ri + nmK;
    q->dRi = q->dRr + nmK;
    q->Phi = q->f0 + n;
    q->uD0 = q->Phi + nm;
    q->MuD = q->uD0 + n;
    q->vD0 = q->MuD + nm;
    q->MvD = q->vD0 + n;
    q->uC0 = q->MvD + nm;
    q->MC = q->uC0 + m;
    q->vC0 = q->MC + nm;
    q->MvC = q->vC0 + m;
    q->dC = q->MvC + nm;
    q->f = q->dC + (size_t)m * m;
    q->uD = q->f + n;
    q->vD = q->uD + n;
    q->uC = q->vD + n;
    q->vC = q->uC + m;
    q->work = q->vC + m;
    if (ct_stepper_init(&q->G, sp->G, 0) != 0 ||
        (sp->S != NULL && ct_stepper_init(&q->S, sp->S, 0) != 0) ||
        (sp->Snew != NULL && ct_stepper_init(&q->Snew, sp->Snew, 0) != 0)) {
        sup_run_free(q);
        return NULL;
    }
    return q;
}

/* [y; v] = base + F u of a stepper for any u: base (2m) and its feedthrough (2m x m). */
static const double *stepper_affine(ct_stepper *s, double *base)
{
    double keep[CT_MAX_CHANNELS];
    const size_t m = (size_t)s->model->m;
    memcpy(keep, s->u, sizeof(double) * m);
    memset(s->u, 0, sizeof(double) * m);
    ct_stepper_outputs(s, base, base + m);
    memcpy(s->u, keep, sizeof(double) * m);
    return feedthrough(s);
}

/* H(0) = D - Re sum_k W_k / p_k of a pole model, n x n. */
static void pole_model_static(const ct_model *g, double *out)
{
    const int n = g->m;
    int k, i;
    for (i = 0; i < n * n; i++) {
        out[i] = g->D[i];
    }
    for (k = 0; k < g->K; k++) {
        const double a = g->pr[k] * g->pr[k] + g->pi[k] * g->pi[k];
        const double ir = g->pr[k] / a, ii = -g->pi[k] / a; /* 1/p */
        for (i = 0; i < n * n; i++) {
            const double wr = g->wr[(size_t)k * n * n + i], wi = g->wi[(size_t)k * n * n + i];
            out[i] -= wr * ir - wi * ii;
        }
    }
}

/* Solve A X = B in place (A n x n, B n x c, row-major), partial pivoting; -1 if singular. */
static int solve_in_place(double *A, double *B, int n, int c)
{
    int i, j, k, p;
    for (k = 0; k < n; k++) {
        double best = fabs(A[k * n + k]);
        p = k;
        for (i = k + 1; i < n; i++) {
            if (fabs(A[i * n + k]) > best) {
                best = fabs(A[i * n + k]);
                p = i;
            }
        }
        if (!(best > 0.0)) {
            return -1;
        }
        if (p != k) {
            for (j = 0; j < n; j++) {
                const double t = A[k * n + j];
                A[k * n + j] = A[p * n + j];
                A[p * n + j] = t;
            }
            for (j = 0; j < c; j++) {
                const double t = B[k * c + j];
                B[k * c + j] = B[p * c + j];
                B[p * c + j] = t;
            }
        }
        for (i = k + 1; i < n; i++) {
            const double l = A[i * n + k] / A[k * n + k];
            for (j = k; j < n; j++) {
                A[i * n + j] -= l * A[k * n + j];
            }
            for (j = 0; j < c; j++) {
                B[i * c + j] -= l * B[k * c + j];
            }
        }
    }
    for (k = n - 1; k >= 0; k--) {
        for (j = 0; j < c; j++) {
            double acc = B[k * c + j];
            for (i = k + 1; i < n; i++) {
                acc -= A[k * n + i] * B[i * c + j];
            }
            B[k * c + j] = acc / A[k * n + k];
        }
    }
    return 0;
}

/* R_k and its x slope at the contacts' positions at time t
   (local.SupportedRollingStepper._window). */
static void sup_residues(ct_sup_run *q, const ct_model *md, double t)
{
    const ct_supports *sp = q->sp;
    const int n = sp->n, m = q->m, K = sp->K;
    int i, j, k;
    q->inside = 0;
    for (i = 0; i < n; i++) {
        for (j = 0; j < m; j++) {
            const double xi = (md->contacts[j / 2] + md->speed * t) - sp->j[i] * md->spacing;
            const double g = (xi - sp->xi0) / sp->dxi;
            const double fl = floor(g);
            const size_t at = ((size_t)i * m + j) * K;
            if (fl >= 0 && fl < sp->X - 1) {
                const size_t row = (size_t)(sp->kind[i] * 2 + j % 2) * sp->X + (size_t)fl;
                const double w = g - fl;
                const double *lr = sp->Wr + row * K, *li = sp->Wi + row * K;
                const double *hr = lr + K, *hi = li + K;
                q->inside = 1;
                for (k = 0; k < K; k++) {
                    const double sr = hr[k] - lr[k], si = hi[k] - li[k];
                    q->Rr[at + k] = lr[k] + w * sr;
                    q->Ri[at + k] = li[k] + w * si;
                    q->dRr[at + k] = sr / sp->dxi;
                    q->dRi[at + k] = si / sp->dxi;
                }
            } else {
                for (k = 0; k < K; k++) {
                    q->Rr[at + k] = q->Ri[at + k] = q->dRr[at + k] = q->dRi[at + k] = 0.0;
                }
            }
        }
    }
}

/* The point's outputs for the forces set (local._at). */
static void sup_at(ct_sup_run *q)
{
    const int n = q->sp->n, m = q->m;
    int i, j;
    for (i = 0; i < n; i++) {
        double f = q->f0[i], u = q->uD0[i], v = q->vD0[i];
        for (j = 0; j < m; j++) {
            f += q->Phi[i * m + j] * q->F[j];
            u += q->MuD[i * m + j] * q->F[j];
            v += q->MvD[i * m + j] * q->F[j];
        }
        q->f[i] = f;
        q->uD[i] = u;
        q->vD[i] = v;
    }
    for (j = 0; j < m; j++) {
        double u = q->uC0[j], v = q->vC0[j];
        for (i = 0; i < n; i++) {
            u += q->MC[j * n + i] * q->f[i];
            v += q->MvC[j * n + i] * q->f[i];
        }
        q->uC[j] = u;
        q->vC[j] = v;
    }
}

/* Everything at the point that does not depend on the forces (local._prepare). */
static int sup_prepare(ct_sup_run *q, const ct_model *md, double t)
{
    const ct_supports *sp = q->sp;
    const int n = sp->n, m = q->m, K = sp->K, c = 1 + m;
    double baseG[2 * CT_MAX_CHANNELS], baseS[2 * CT_MAX_CHANNELS];
    double bD[CT_MAX_CHANNELS], bV[CT_MAX_CHANNELS], MA[CT_MAX_CHANNELS * CT_MAX_CHANNELS];
    double MvA[CT_MAX_CHANNELS * CT_MAX_CHANNELS];
    double *lhs = q->work, *rhs = q->work + n * n;
    const double *FG = stepper_affine(&q->G, baseG), *FS = NULL;
    int i, j, k, e;
    if (sp->S != NULL) {
        FS = stepper_affine(&q->S, baseS);
    }
    for (i = 0; i < n; i++) {
        double b = 0.0, v = 0.0;
        for (k = 0; k < K; k++) {
            const double xr = q->Ar[k * n + i], xi = q->Ai[k * n + i];
            b += xr;
            v += sp->pr[k] * xr - sp->pi[k] * xi;
        }
        bD[i] = b + baseG[i];
        bV[i] = v + baseG[n + i];
    }
    sup_residues(q, md, t);
    for (i = 0; i < n; i++) {
        for (j = 0; j < m; j++) {
            const size_t at = ((size_t)i * m + j) * K;
            double a = 0.0, av = 0.0, sl = 0.0;
            for (k = 0; k < K; k++) {
                const double rr = q->Rr[at + k], ri = q->Ri[at + k];
                const double br = q->br[k], bi = q->bi[k];
                const double pbr = sp->pr[k] * br - sp->pi[k] * bi + 1.0;
                const double pbi = sp->pr[k] * bi + sp->pi[k] * br;
                a += rr * br - ri * bi;               /* Re(beta R) */
                av += rr * pbr - ri * pbi;            /* Re((p beta + 1) R) */
                sl += q->dRr[at + k] * br - q->dRi[at + k] * bi; /* Re(beta dR) */
            }
            MA[i * m + j] = a;
            MvA[i * m + j] = av;
            q->MC[j * n + i] = a;
            q->MvC[j * n + i] = md->speed * sl + av;
        }
    }
    for (j = 0; j < m; j++) {
        double u = 0.0, v = 0.0;
        for (i = 0; i < n; i++) {
            const size_t at = ((size_t)i * m + j) * K;
            for (k = 0; k < K; k++) {
                const double zr = q->Cr[k * n + i], zi = q->Ci[k * n + i];
                const double rr = q->Rr[at + k], ri = q->Ri[at + k];
                /* Re(R z) and Re((v dR + p R) z). */
                const double tr = md->speed * q->dRr[at + k] + sp->pr[k] * rr - sp->pi[k] * ri;
                const double ti = md->speed * q->dRi[at + k] + sp->pr[k] * ri + sp->pi[k] * rr;
                u += rr * zr - ri * zi;
                v += tr * zr - ti * zi;
            }
        }
        q->uC0[j] = u;
        q->vC0[j] = v;
    }
    /* K0 = diag(a0) + FS (displacement rows); lhs = I + K0 FG_y + diag(a1) FG_v. */
    for (i = 0; i < n; i++) {
        for (e = 0; e < n; e++) {
            double acc = (i == e ? 1.0 : 0.0) + sp->a1[i] * FG[(n + i) * n + e];
            acc += sp->a0[i] * FG[i * n + e];
            for (k = 0; FS != NULL && k < n; k++) {
                acc += FS[i * n + k] * FG[k * n + e];
            }
            lhs[i * n + e] = acc;
        }
        {
            double r0 = -sp->a0[i] * bD[i] - sp->a1[i] * bV[i];
            if (FS != NULL) {
                r0 -= baseS[i];
                for (k = 0; k < n; k++) {
                    r0 -= FS[i * n + k] * bD[k];
                }
            }
            rhs[i * c] = r0;
        }
        for (j = 0; j < m; j++) {
            double acc = -sp->a0[i] * MA[i * m + j] - sp->a1[i] * MvA[i * m + j];
            for (k = 0; FS != NULL && k < n; k++) {
                acc -= FS[i * n + k] * MA[k * m + j];
            }
            rhs[i * c + 1 + j] = acc;
        }
    }
    if (solve_in_place(lhs, rhs, n, c) != 0) {
        return -1;
    }
    for (i = 0; i < n; i++) {
        q->f0[i] = rhs[i * c];
        for (j = 0; j < m; j++) {
            q->Phi[i * m + j] = rhs[i * c + 1 + j];
        }
    }
    for (i = 0; i < n; i++) {
        double u = bD[i], v = bV[i];
        for (e = 0; e < n; e++) {
            u += FG[i * n + e] * q->f0[e];
            v += FG[(n + i) * n + e] * q->f0[e];
        }
        q->uD0[i] = u;
        q->vD0[i] = v;
        for (j = 0; j < m; j++) {
            double a = MA[i * m + j], av = MvA[i * m + j];
            for (e = 0; e < n; e++) {
                a += FG[i * n + e] * q->Phi[e * m + j];
                av += FG[(n + i) * n + e] * q->Phi[e * m + j];
            }
            q->MuD[i * m + j] = a;
            q->MvD[i * m + j] = av;
        }
    }
    for (j = 0; j < m; j++) {
        for (k = 0; k < m; k++) {
            double acc = 0.0;
            for (i = 0; i < n; i++) {
                acc += q->MC[j * n + i] * q->Phi[i * m + k];
            }
            q->dC[j * m + k] = acc;
        }
    }
    sup_at(q);
    return 0;
}

/* The modal coefficients E = e^{ph}, alpha and beta of a step h, kept for the last h: a
   fixed-step host passes the same h at every call, and the five transcendental functions
   per pole need not be taken again (local.SupportedRollingStepper keeps them by step). */
static void sup_modal_coefficients(ct_sup_run *q, double h)
{
    const ct_supports *sp = q->sp;
    if (h != q->disc_h) {
        ct_hold_exact(sp->pr, sp->pi, sp->K, h, q->cEr, q->cEi, q->calr, q->cali, q->cbr,
                          q->cbi, NULL, NULL);
        q->disc_h = h;
    }
}

/* Advance the modal states by h (local.SupportedRollingStepper.step):
   x <- E (x + beta g) + alpha g, with g = R F (A) or f (C) at the point. */
static void sup_step_modal(ct_sup_run *q, double h)
{
    const ct_supports *sp = q->sp;
    const int n = sp->n, m = q->m, K = sp->K;
    int i, j, k;
    sup_modal_coefficients(q, h);
    for (k = 0; k < K; k++) {
        const double Er = q->cEr[k], Ei = q->cEi[k];
        const double br = q->cbr[k], bi = q->cbi[k], alr = q->calr[k], ali = q->cali[k];
        for (i = 0; i < n; i++) {
            double gr = 0.0, gi = 0.0, xr, xi;
            for (j = 0; j < m; j++) {
                const size_t at = ((size_t)i * m + j) * K + k;
                gr += q->Rr[at] * q->F[j];
                gi += q->Ri[at] * q->F[j];
            }
            /* A: the drive R F of this pole. */
            xr = q->Ar[k * n + i] + (q->br[k] * gr - q->bi[k] * gi);
            xi = q->Ai[k * n + i] + (q->br[k] * gi + q->bi[k] * gr);
            q->Ar[k * n + i] = (Er * xr - Ei * xi) + (alr * gr - ali * gi);
            q->Ai[k * n + i] = (Er * xi + Ei * xr) + (alr * gi + ali * gr);
            /* C: the loop force f, real. */
            xr = q->Cr[k * n + i] + q->br[k] * q->f[i];
            xi = q->Ci[k * n + i] + q->bi[k] * q->f[i];
            q->Cr[k * n + i] = (Er * xr - Ei * xi) + alr * q->f[i];
            q->Ci[k * n + i] = (Er * xi + Ei * xr) + ali * q->f[i];
        }
        q->br[k] = br;
        q->bi[k] = bi;
    }
}

static int sup_step(ct_sup_run *q, double h)
{
    sup_step_modal(q, h);
    ct_stepper_set_input(&q->G, q->f);
    if (ct_stepper_step(&q->G, h) != 0) {
        return -1;
    }
    if (q->sp->S != NULL) {
        ct_stepper_set_input(&q->S, q->uD);
        if (ct_stepper_step(&q->S, h) != 0) {
            return -1;
        }
    }
    if (q->sp->Snew != NULL) {
        ct_stepper_set_input(&q->Snew, q->uD);
        if (ct_stepper_step(&q->Snew, h) != 0) {
            return -1;
        }
    }
    return 0;
}

/* Static start for the forces u (local.SupportedRollingStepper.reset). */
static int sup_reset(ct_sup_run *q, const ct_model *md, const double *u)
{
    const ct_supports *sp = q->sp;
    const int n = sp->n, m = q->m, K = sp->K;
    double G0[CT_MAX_CHANNELS * CT_MAX_CHANNELS], S0[CT_MAX_CHANNELS * CT_MAX_CHANNELS];
    double A[CT_MAX_CHANNELS * CT_MAX_CHANNELS], uD[CT_MAX_CHANNELS], f[CT_MAX_CHANNELS];
    int i, j, k, e;
    for (j = 0; j < m; j++) {
        q->F[j] = u ? u[j] : 0.0;
    }
    sup_residues(q, md, 0.0);
    memset(uD, 0, sizeof uD);
    for (k = 0; k < K; k++) {
        const double a = sp->pr[k] * sp->pr[k] + sp->pi[k] * sp->pi[k];
        const double ir = -sp->pr[k] / a, ii = sp->pi[k] / a; /* -1/p */
        q->br[k] = q->bi[k] = 0.0;
        for (i = 0; i < n; i++) {
            double gr = 0.0, gi = 0.0;
            for (j = 0; j < m; j++) {
                const size_t at = ((size_t)i * m + j) * K + k;
                gr += q->Rr[at] * q->F[j];
                gi += q->Ri[at] * q->F[j];
            }
            q->Ar[k * n + i] = gr * ir - gi * ii;
            q->Ai[k * n + i] = gr * ii + gi * ir;
            uD[i] += q->Ar[k * n + i];
        }
    }
    pole_model_static(sp->G, G0);
    if (sp->S != NULL) {
        pole_model_static(sp->S, S0);
    } else {
        memset(S0, 0, sizeof S0);
    }
    for (i = 0; i < n; i++) {
        S0[i * n + i] += sp->a0[i]; /* dK(0) */
    }
    for (i = 0; i < n; i++) { /* (I + G0 dK0) u_D = u_A */
        for (e = 0; e < n; e++) {
            double acc = i == e ? 1.0 : 0.0;
            for (k = 0; k < n; k++) {
                acc += G0[i * n + k] * S0[k * n + e];
            }
            A[i * n + e] = acc;
        }
    }
    if (solve_in_place(A, uD, n, 1) != 0) {
        return -1;
    }
    for (i = 0; i < n; i++) {
        double acc = 0.0;
        for (e = 0; e < n; e++) {
            acc -= S0[i * n + e] * uD[e];
        }
        f[i] = acc;
    }
    for (k = 0; k < K; k++) {
        const double a = sp->pr[k] * sp->pr[k] + sp->pi[k] * sp->pi[k];
        for (i = 0; i < n; i++) {
            q->Cr[k * n + i] = -f[i] * sp->pr[k] / a;
            q->Ci[k * n + i] = f[i] * sp->pi[k] / a;
        }
    }
    ct_stepper_reset(&q->G, f);
    if (sp->S != NULL) {
        ct_stepper_reset(&q->S, uD);
    }
    if (sp->Snew != NULL) {
        ct_stepper_reset(&q->Snew, uD);
    }
    return sup_prepare(q, md, 0.0);
}

static size_t sup_state_size(const ct_sup_run *q)
{
    const ct_supports *sp = q->sp;
    size_t n = 4 * (size_t)sp->K * sp->n + 2 * (size_t)sp->K + (size_t)q->m;
    n += ct_stepper_state_size(&q->G);
    if (sp->S != NULL) {
        n += ct_stepper_state_size(&q->S);
    }
    if (sp->Snew != NULL) {
        n += ct_stepper_state_size(&q->Snew);
    }
    return n;
}

static void sup_get_state(const ct_sup_run *q, double *buf)
{
    const ct_supports *sp = q->sp;
    const size_t modal = 4 * (size_t)sp->K * sp->n + 2 * (size_t)sp->K;
    memcpy(buf, q->Ar, sizeof(double) * modal);
    buf += modal;
    memcpy(buf, q->F, sizeof(double) * (size_t)q->m);
    buf += q->m;
    ct_stepper_get_state(&q->G, buf);
    buf += ct_stepper_state_size(&q->G);
    if (sp->S != NULL) {
        ct_stepper_get_state(&q->S, buf);
        buf += ct_stepper_state_size(&q->S);
    }
    if (sp->Snew != NULL) {
        ct_stepper_get_state(&q->Snew, buf);
    }
}

static void sup_set_state(ct_sup_run *q, const ct_model *md, double t, const double *buf)
{
    const ct_supports *sp = q->sp;
    const size_t modal = 4 * (size_t)sp->K * sp->n + 2 * (size_t)sp->K;
    memcpy(q->Ar, buf, sizeof(double) * modal);
    buf += modal;
    memcpy(q->F, buf, sizeof(double) * (size_t)q->m);
    buf += q->m;
    ct_stepper_set_state(&q->G, buf);
    buf += ct_stepper_state_size(&q->G);
    if (sp->S != NULL) {
        ct_stepper_set_state(&q->S, buf);
        buf += ct_stepper_state_size(&q->S);
    }
    if (sp->Snew != NULL) {
        ct_stepper_set_state(&q->Snew, buf);
    }
    (void)sup_prepare(q, md, t); /* a valid state keeps the loop solvable */
}

void ct_track_support_forces(ct_track *tr, double *out)
{
    ct_sup_run *q = tr->sup;
    const ct_supports *sp;
    double base[2 * CT_MAX_CHANNELS];
    const double *F = NULL;
    int i, k;
    if (q == NULL) {
        return;
    }
    sp = q->sp;
    if (sp->Snew != NULL) {
        F = stepper_affine(&q->Snew, base);
    }
    for (i = 0; i < sp->n; i++) {
        double force = sp->na0[i] * q->uD[i] + sp->na1[i] * q->vD[i];
        if (F != NULL) {
            force += base[i];
            for (k = 0; k < sp->n; k++) {
                force += F[i * sp->n + k] * q->uD[k];
            }
        }
        out[i] = sp->sign[i] * force;
    }
}

/* ------------------------------------------------------------------ the whole track */

#define CT_PI 3.141592653589793 /* math.pi */

int ct_track_init(ct_track *tr, const ct_model *md)
{
    int p;
    memset(tr, 0, sizeof *tr);
    tr->model = md;
    tr->n_parts = 1 + md->n_harmonics;
    tr->parts = calloc((size_t)tr->n_parts, sizeof(ct_stepper));
    tr->ycr = calloc((size_t)(2 * md->n_corrections * md->m) + 1, sizeof(double));
    if (tr->parts == NULL || tr->ycr == NULL) {
        ct_track_free(tr);
        return -1;
    }
    tr->yci = tr->ycr + md->n_corrections * md->m;
    for (p = 0; p < tr->n_parts; p++) {
        const ct_model *part = p == 0 ? md : &md->harmonics[p - 1];
        if (ct_stepper_init(&tr->parts[p], part, p > 0) != 0) {
            ct_track_free(tr);
            return -1;
        }
    }
    /* fmu_src.rolling.RollingStepper.from_model: 2 pi v / L */
    tr->omega = md->rolling ? 2 * CT_PI * md->speed / md->spacing : 0.0;
    if (md->sup != NULL) {
        tr->sup = sup_run_new(md->sup, md->m);
        if (tr->sup == NULL || sup_reset(tr->sup, md, NULL) != 0) {
            ct_track_free(tr);
            return -1;
        }
    }
    return 0;
}

void ct_track_free(ct_track *tr)
{
    int p;
    if (tr->parts != NULL) {
        for (p = 0; p < tr->n_parts; p++) {
            ct_stepper_free(&tr->parts[p]);
        }
    }
    free(tr->parts);
    free(tr->ycr);
    sup_run_free(tr->sup);
    memset(tr, 0, sizeof *tr);
}

/* C_n u_ref for every correction, after u_ref changed. */
static void reference_products(ct_track *tr)
{
    const ct_model *md = tr->model;
    const int m = md->m;
    int q, i, j;
    for (q = 0; q < md->n_corrections; q++) {
        const double *Cr = md->cr + (size_t)q * m * m, *Ci = md->ci + (size_t)q * m * m;
        for (i = 0; i < m; i++) {
            double ar = 0.0, ai = 0.0;
            for (j = 0; j < m; j++) {
                ar += Cr[i * m + j] * tr->u_ref[j];
                ai += Ci[i * m + j] * tr->u_ref[j];
            }
            tr->ycr[q * m + i] = ar;
            tr->yci[q * m + i] = ai;
        }
    }
}

void ct_track_reset(ct_track *tr, const double *u0)
{
    int p;
    for (p = 0; p < tr->n_parts; p++) {
        ct_stepper_reset(&tr->parts[p], u0);
    }
    memcpy(tr->u, tr->parts[0].u, sizeof(double) * (size_t)tr->model->m);
    memcpy(tr->u_ref, tr->parts[0].u, sizeof(double) * (size_t)tr->model->m);
    reference_products(tr);
    tr->t = 0.0;
    if (tr->sup != NULL) {
        (void)sup_reset(tr->sup, tr->model, u0); /* solvable: checked at ct_track_init */
    }
}

void ct_track_set_input(ct_track *tr, const double *u)
{
    int p;
    memcpy(tr->u, u, sizeof(double) * (size_t)tr->model->m);
    for (p = 0; p < tr->n_parts; p++) {
        ct_stepper_set_input(&tr->parts[p], u);
    }
    if (tr->sup != NULL) {
        memcpy(tr->sup->F, u, sizeof(double) * (size_t)tr->model->m);
        sup_at(tr->sup);
    }
}

/* The modulation 2 e^{i n Omega t} of harmonic part p >= 1 (fmu_src.rolling._factors). */
static void factor(const ct_track *tr, int p, double t, double *cr, double *ci)
{
    const double theta = tr->model->harmonic_n[p - 1] * tr->omega * t;
    *cr = 2.0 * cos(theta);
    *ci = 2.0 * sin(theta);
}

/* y += Re(c (a + i b)) and v += Re(c (va + i vb + i n Omega (a + i b))) for part p. */
static void modulate(const ct_track *tr, int p, double t, const double *yp, const double *vp,
                     double *y, double *v)
{
    const int m = tr->model->m;
    const double nw = tr->model->harmonic_n[p - 1] * tr->omega;
    double cr, ci;
    int i;
    factor(tr, p, t, &cr, &ci);
    for (i = 0; i < m; i++) {
        if (y) {
            y[i] += cr * yp[i] - ci * yp[m + i];
        }
        if (v) {
            v[i] += cr * (vp[i] - nw * yp[m + i]) - ci * (vp[m + i] + nw * yp[i]);
        }
    }
}

/* y += Re(c_n C_n u_ref) and v += Re(c_n i n Omega C_n u_ref) for every correction
   (c_0 = 1, c_n = 2 e^{i n Omega t}), as fmu_src.rolling.RollingStepper.outputs. */
static void corrections(const ct_track *tr, double t, double *y, double *v)
{
    const ct_model *md = tr->model;
    const int m = md->m;
    int q, i;
    for (q = 0; q < md->n_corrections; q++) {
        const int n = md->correction_n[q];
        const double theta = n * tr->omega * t, nw = n * tr->omega;
        const double cr = n == 0 ? 1.0 : 2.0 * cos(theta), ci = n == 0 ? 0.0 : 2.0 * sin(theta);
        for (i = 0; i < m; i++) {
            const double ar = tr->ycr[q * m + i], ai = tr->yci[q * m + i];
            if (y) {
                y[i] += cr * ar - ci * ai;
            }
            if (v && n != 0) {
                v[i] += cr * (-nw * ai) - ci * (nw * ar);
            }
        }
    }
}

void ct_track_outputs(ct_track *tr, double *y, double *v)
{
    double yp[2 * CT_MAX_CHANNELS], vp[2 * CT_MAX_CHANNELS];
    int p;
    ct_stepper_outputs(&tr->parts[0], y, v);
    for (p = 1; p < tr->n_parts; p++) {
        /* The velocity term needs the displacement of the part as well. */
        ct_stepper_outputs(&tr->parts[p], yp, v ? vp : NULL);
        modulate(tr, p, tr->t, yp, vp, y, v);
    }
    corrections(tr, tr->t, y, v);
    if (tr->sup != NULL) {
        int i;
        for (i = 0; i < tr->model->m; i++) {
            if (y) {
                y[i] += tr->sup->uC[i];
            }
            if (v) {
                v[i] += tr->sup->vC[i];
            }
        }
    }
}

void ct_track_compliance(ct_track *tr, double *C)
{
    double Cp[2 * CT_MAX_CHANNELS * CT_MAX_CHANNELS];
    const int m = tr->model->m;
    int p, i;
    ct_stepper_compliance(&tr->parts[0], C);
    for (p = 1; p < tr->n_parts; p++) {
        double cr, ci;
        factor(tr, p, tr->t, &cr, &ci);
        ct_stepper_compliance(&tr->parts[p], Cp);
        for (i = 0; i < m * m; i++) {
            C[i] += cr * Cp[i] - ci * Cp[m * m + i];
        }
    }
    for (i = 0; tr->sup != NULL && i < m * m; i++) {
        C[i] += tr->sup->dC[i];
    }
}

int ct_track_step(ct_track *tr, double h)
{
    int p;
    for (p = 0; p < tr->n_parts; p++) {
        if (ct_stepper_step(&tr->parts[p], h) != 0) {
            return -1;
        }
    }
    if (tr->sup != NULL && sup_step(tr->sup, h) != 0) {
        return -1;
    }
    tr->t += h;
    if (tr->sup != NULL && sup_prepare(tr->sup, tr->model, tr->t) != 0) {
        return -1;
    }
    return 0;
}

int ct_track_n_states(const ct_track *tr)
{
    int p, n = 0;
    for (p = 0; p < tr->n_parts; p++) {
        n += tr->parts[p].model->n_states;
    }
    return n;
}

void ct_track_me_project(ct_track *tr)
{
    int p;
    for (p = 0; p < tr->n_parts; p++) {
        ct_me_project(&tr->parts[p]);
    }
}

void ct_track_me_get_states(const ct_track *tr, double *x)
{
    int p;
    for (p = 0; p < tr->n_parts; p++) {
        ct_me_get_states(&tr->parts[p], x);
        x += tr->parts[p].model->n_states;
    }
}

void ct_track_me_set_states(ct_track *tr, const double *x)
{
    int p;
    for (p = 0; p < tr->n_parts; p++) {
        ct_me_set_states(&tr->parts[p], x);
        x += tr->parts[p].model->n_states;
    }
}

void ct_track_me_derivatives(const ct_track *tr, double *dx)
{
    int p;
    for (p = 0; p < tr->n_parts; p++) {
        ct_me_derivatives(&tr->parts[p], dx);
        dx += tr->parts[p].model->n_states;
    }
}

void ct_track_me_nominals(const ct_track *tr, double force, double *x)
{
    int p, k, j;
    for (p = 0; p < tr->n_parts; p++) {
        const ct_model *md = tr->parts[p].model;
        for (k = 0; k < md->K; k++) {
            const double nominal = force / hypot(md->pr[k], md->pi[k]);
            for (j = 0; j < rank_of(md, k); j++) {
                *x++ = nominal;
                if (md->pi[k] != 0.0) {
                    *x++ = nominal;
                }
            }
        }
    }
}

void ct_track_me_outputs(const ct_track *tr, double t, double *y, double *v)
{
    double yp[2 * CT_MAX_CHANNELS], vp[2 * CT_MAX_CHANNELS];
    int p;
    ct_me_outputs(&tr->parts[0], y, v);
    for (p = 1; p < tr->n_parts; p++) {
        ct_me_outputs(&tr->parts[p], yp, v ? vp : NULL);
        modulate(tr, p, t, yp, vp, y, v);
    }
    corrections(tr, t, y, v);
}

void ct_track_zero(ct_track *tr)
{
    const size_t m = (size_t)tr->model->m;
    int p;
    for (p = 0; p < tr->n_parts; p++) {
        ct_stepper *s = &tr->parts[p];
        memset(s->xr, 0, sizeof(double) * 2 * (size_t)s->model->K * m);
        if (s->zr != NULL) {
            memset(s->zr, 0, sizeof(double) * 2 * (size_t)s->model->K * m);
        }
        memset(s->u, 0, sizeof(double) * m);
        memset(s->u_prev, 0, sizeof(double) * m);
        state_changed(s);
    }
    memset(tr->u, 0, sizeof(double) * m);
    memset(tr->u_ref, 0, sizeof(double) * m);
    reference_products(tr);
}

/* The parts' states, then u_ref and t. */
size_t ct_track_state_size(const ct_track *tr)
{
    size_t n = 1 + (size_t)tr->model->m;
    int p;
    for (p = 0; p < tr->n_parts; p++) {
        n += ct_stepper_state_size(&tr->parts[p]);
    }
    return n + (tr->sup != NULL ? sup_state_size(tr->sup) : 0);
}

void ct_track_get_state(const ct_track *tr, double *buf)
{
    int p;
    for (p = 0; p < tr->n_parts; p++) {
        ct_stepper_get_state(&tr->parts[p], buf);
        buf += ct_stepper_state_size(&tr->parts[p]);
    }
    memcpy(buf, tr->u_ref, sizeof(double) * (size_t)tr->model->m);
    buf[tr->model->m] = tr->t;
    if (tr->sup != NULL) {
        sup_get_state(tr->sup, buf + tr->model->m + 1);
    }
}

void ct_track_set_state(ct_track *tr, const double *buf)
{
    int p;
    for (p = 0; p < tr->n_parts; p++) {
        ct_stepper_set_state(&tr->parts[p], buf);
        buf += ct_stepper_state_size(&tr->parts[p]);
    }
    memcpy(tr->u, tr->parts[0].u, sizeof(double) * (size_t)tr->model->m);
    memcpy(tr->u_ref, buf, sizeof(double) * (size_t)tr->model->m);
    reference_products(tr);
    tr->t = buf[tr->model->m];
    if (tr->sup != NULL) {
        sup_set_state(tr->sup, tr->model, tr->t, buf + tr->model->m + 1);
    }
}
