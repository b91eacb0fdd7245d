/* Sealed text resources; see sealed_file.h. C99, libc and libm only. */
#include "sealed_file.h"

#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

unsigned long sf_crc32_update(unsigned long crc, const void *data, size_t n)
{
    /* CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), as zlib.crc32(data, crc). */
    const unsigned char *p = (const unsigned char *)data;
    size_t i;
    int b;
    crc = ~crc & 0xFFFFFFFFUL;
    for (i = 0; i < n; i++) {
        crc ^= p[i];
        for (b = 0; b < 8; b++) {
            crc = (crc >> 1) ^ (0xEDB88320UL & (0UL - (crc & 1UL)));
        }
    }
    return ~crc & 0xFFFFFFFFUL;
}

static unsigned long crc32_of(const char *data, size_t n) { return sf_crc32_update(0, data, n); }

int sf_open(sf_reader *r, const char *path, const char *const schemas[], char *err,
            size_t errlen)
{
    FILE *f;
    long size;
    char *buf, *crcline = NULL, *q, *first;
    unsigned long crc;

    memset(r, 0, sizeof *r);
    f = fopen(path, "rb");
    if (f == NULL) {
        snprintf(err, errlen, "cannot read resource %s: %s", path, strerror(errno));
        return -1;
    }
    if (fseek(f, 0, SEEK_END) != 0 || (size = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        snprintf(err, errlen, "cannot read resource %s", path);
        return -1;
    }
    buf = malloc((size_t)size + 1);
    if (buf == NULL || fread(buf, 1, (size_t)size, f) != (size_t)size) {
        fclose(f);
        free(buf);
        snprintf(err, errlen, "cannot read resource %s", path);
        return -1;
    }
    fclose(f);
    buf[size] = '\0';
    r->buf = buf;
    if (memchr(buf, '\0', (size_t)size) != NULL) {
        snprintf(err, errlen, "resource %s is not a %s file (binary data)", path, schemas[0]);
        goto fail;
    }
    for (q = buf; (q = strstr(q, "\ncrc32 ")) != NULL; q++) {
        crcline = q + 1;
    }
    if (crcline == NULL) {
        snprintf(err, errlen, "resource %s is invalid: it has no crc32 line (truncated?)", path);
        goto fail;
    }
    crc = strtoul(crcline + 6, &q, 16);
    if (q == crcline + 6) {
        snprintf(err, errlen, "resource %s is invalid: its crc32 line is malformed", path);
        goto fail;
    }
    if (crc32_of(buf, (size_t)(crcline - buf)) != crc) {
        snprintf(err, errlen, "resource %s is invalid: checksum mismatch: the resource file is "
                 "corrupted or edited", path);
        goto fail;
    }
    r->crc = crc;
    r->p = buf;
    r->end = crcline;
    first = sf_next_line(r);
    for (r->schema = 0; first != NULL && schemas[r->schema] != NULL; r->schema++) {
        if (strcmp(first, schemas[r->schema]) == 0) {
            return 0;
        }
    }
    {
        char known[256] = "";
        int k;
        for (k = 0; schemas[k] != NULL; k++) {
            size_t used = strlen(known);
            snprintf(known + used, sizeof known - used, "%s'%s'", k ? " or " : "", schemas[k]);
        }
        snprintf(err, errlen, "resource %s is invalid: its schema must be %s", path, known);
    }
fail:
    sf_close(r);
    return -1;
}

void sf_close(sf_reader *r)
{
    free(r->buf);
    memset(r, 0, sizeof *r);
}

char *sf_next_line(sf_reader *r)
{
    char *start = r->p, *nl;
    if (r->p == NULL || r->p >= r->end) {
        return NULL;
    }
    nl = memchr(r->p, '\n', (size_t)(r->end - r->p));
    if (nl == NULL) {
        return NULL;
    }
    *nl = '\0';
    r->p = nl + 1;
    r->line++;
    return start;
}

/* Characters that can be part of a number strtod reads (decimal, hexadecimal, inf, nan). */
static int number_char(char c)
{
    return (c >= '0' && c <= '9') || strchr("+-.eExXpPaAbBcCdDfFiInNtTyY", c) != NULL;
}

double sf_strtod(const char *s, char **end)
{
    const char *dp = localeconv()->decimal_point;
    char buf[128], *be;
    size_t n = 0, dpl, used, k;
    const char *p = s;
    double v;
    if (dp == NULL || strcmp(dp, ".") == 0) {
        return strtod(s, end);
    }
    /* A copy of the token with '.' spelled as this locale's decimal point, so that the
       conversion and its rounding stay the C library's own. */
    dpl = strlen(dp);
    while (*p == ' ' || *p == '\t') {
        p++;
    }
    while (number_char(*p) && n + dpl + 1 < sizeof buf) {
        if (*p == '.') {
            memcpy(buf + n, dp, dpl);
            n += dpl;
        } else {
            buf[n++] = *p;
        }
        p++;
    }
    buf[n] = '\0';
    v = strtod(buf, &be);
    if (end != NULL) {
        /* Map the end of the conversion in the copy back to the original text. */
        used = (size_t)(be - buf);
        p = s;
        while (*p == ' ' || *p == '\t') {
            p++;
        }
        if (used == 0) {
            *end = (char *)s;
        } else {
            for (k = 0; k < used; p++) {
                k += *p == '.' ? dpl : 1;
            }
            *end = (char *)p;
        }
    }
    return v;
}

int sf_numbers(char *line, double *out, int n)
{
    int i;
    char *q = line, *e;
    for (i = 0; i < n; i++) {
        errno = 0;
        out[i] = sf_strtod(q, &e);
        if (e == q || errno == ERANGE || !isfinite(out[i])) {
            return -1;
        }
        q = e;
    }
    while (*q == ' ') {
        q++;
    }
    return *q == '\0' ? 0 : -1;
}

int sf_starts(const char *line, const char *key)
{
    size_t n = strlen(key);
    return strncmp(line, key, n) == 0 && (line[n] == ' ' || line[n] == '\0');
}
