/* Sealed text resources: ASCII files of one record per line whose last line is
 * "crc32 <8 hex digits>", the CRC-32 (zlib) of every byte before it. The CurvedTrack model
 * file (fmu_src/model_file.py) and the TwoAxleVehicle configuration
 * (vehicle_demo/native_vehicle.py) are written this way, so a truncated, edited or corrupted
 * resource is refused at instantiation rather than read wrongly. */
#ifndef SEALED_FILE_H
#define SEALED_FILE_H

#include <stddef.h>

typedef struct {
    char *buf;  /* the whole file, NUL-terminated; owned */
    char *p;    /* start of the next line */
    char *end;  /* start of the crc32 line: the end of the checked body */
    int line;   /* number of the line returned last (1-based) */
    unsigned long crc;
    int schema; /* index in the schemas given to sf_open of the file's first line */
} sf_reader;

/* Read path and verify its checksum and first line: one of the NULL-terminated schemas.
   Returns 0, or -1 with a message in err (nothing to free). */
int sf_open(sf_reader *r, const char *path, const char *const schemas[], char *err,
            size_t errlen);
void sf_close(sf_reader *r);
/* The next line of the body as a NUL-terminated string, or NULL at the end. */
char *sf_next_line(sf_reader *r);
/* CRC-32 of n bytes continuing crc (0 to start), as zlib.crc32(data, crc). */
unsigned long sf_crc32_update(unsigned long crc, const void *data, size_t n);
/* strtod as in the "C" locale whatever the process's locale (the files always use a '.'
   decimal point; a host may run in a decimal-comma locale such as de_DE). */
double sf_strtod(const char *s, char **end);
/* Parse exactly n finite numbers from line; returns 0 or -1. */
int sf_numbers(char *line, double *out, int n);
/* Whether line is the record key (followed by a space or the end of the line). */
int sf_starts(const char *line, const char *key);

#endif
