/* ${P}_main.c: the reference driver of ${P}_model.c (written by famcli export c).
 *
 * Reads camera frames as binary PPM (P6, RGB) or PGM (P5, grey) files, 8 bits per sample, and
 * prints one line per frame: the file, the best window's left column, the heading offset to turn
 * by (degrees, counter-clockwise positive) and its familiarity. This is the loop an autopilot
 * runs (Paparazzi, PX4): frame in, ${P}_window_step, turn by yaw_deg.
 *
 *   cc -std=c99 -O2 ${P}_main.c ${P}_model.c -lm -o ${P}_homing
 *   ./${P}_homing [--hfov DEG] [--step PX] [--vectors] [--candidates] [--repeat N] FRAME.ppm...
 *
 * --vectors also prints each whole frame's encoded vector, --candidates every window's familiarity;
 * --repeat N takes each step N times and prints its processor time per step (clock()).
 */
#include "${P}_model.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* A whole number token in [1, max], else 0. */
static long positive_at_most(const char *tok, long max)
{
    char *end;
    long v;
    errno = 0;
    v = strtol(tok, &end, 10);
    return (errno == 0 && end != tok && *end == '\0' && v >= 1 && v <= max) ? v : 0;
}

static int read_token(FILE *f, char *buf, int size)
{
    int c, n = 0;
    do { /* skip white space and # comments */
        c = fgetc(f);
        if (c == '#')
            while (c != '\n' && c != EOF) c = fgetc(f);
    } while (c == ' ' || c == '\t' || c == '\r' || c == '\n');
    while (c != EOF && c != ' ' && c != '\t' && c != '\r' && c != '\n' && n < size - 1) {
        buf[n++] = (char)c;
        c = fgetc(f);
    }
    buf[n] = '\0';
    return n > 0;
}

/* A P5/P6 file with maxval 255; returns the pixels (malloc'd) or NULL with a message. */
static unsigned char *read_pnm(const char *path, int *width, int *height, int *channels)
{
    char magic[8], tok[32];
    int maxval;
    size_t n;
    unsigned char *pixels;
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, "Error: cannot open %s\n", path);
        return NULL;
    }
    if (!read_token(f, magic, sizeof magic) || (strcmp(magic, "P5") != 0 && strcmp(magic, "P6") != 0)) {
        fprintf(stderr, "Error: %s is not a binary PGM (P5) or PPM (P6) file\n", path);
        fclose(f);
        return NULL;
    }
    *channels = magic[1] == '6' ? 3 : 1;
    if (!read_token(f, tok, sizeof tok) || (*width = (int)positive_at_most(tok, 1L << 30)) < 1 ||
        !read_token(f, tok, sizeof tok) || (*height = (int)positive_at_most(tok, 1L << 30)) < 1 ||
        !read_token(f, tok, sizeof tok) || (maxval = (int)positive_at_most(tok, 65535)) != 255) {
        fprintf(stderr, "Error: %s: needs a positive width and height and maxval 255\n", path);
        fclose(f);
        return NULL;
    }
    /* the header's size is not trusted: a frame above the model's cap is refused before any allocation */
    if (*width > ${P_UP}_MAX_FRAME_SIDE || *height > ${P_UP}_MAX_FRAME_SIDE ||
        (long long)*width * (long long)*height > ${P_UP}_MAX_FRAME_PIXELS) {
        fprintf(stderr, "Error: %s: a frame of %dx%d pixels is above the limit of %ld pixels (at most %d a side)\n",
                path, *width, *height, (long)${P_UP}_MAX_FRAME_PIXELS, ${P_UP}_MAX_FRAME_SIDE);
        fclose(f);
        return NULL;
    }
    n = (size_t)*width * (size_t)*height * (size_t)*channels;
    pixels = (unsigned char *)malloc(n);
    if (pixels == NULL || fread(pixels, 1, n, f) != n) {
        fprintf(stderr, "Error: %s: truncated (needs %lu bytes of pixels)\n", path, (unsigned long)n);
        free(pixels);
        fclose(f);
        return NULL;
    }
    fclose(f);
    return pixels;
}

int main(int argc, char **argv)
{
    double hfov_deg = 90.0;
    int step_px = 1, vectors = 0, candidates = 0, repeat = 0, a, status = 0;
    for (a = 1; a < argc && strncmp(argv[a], "--", 2) == 0; a++) {
        if (strcmp(argv[a], "--hfov") == 0 && a + 1 < argc) hfov_deg = atof(argv[++a]);
        else if (strcmp(argv[a], "--step") == 0 && a + 1 < argc) step_px = atoi(argv[++a]);
        else if (strcmp(argv[a], "--vectors") == 0) vectors = 1;
        else if (strcmp(argv[a], "--candidates") == 0) candidates = 1;
        else if (strcmp(argv[a], "--repeat") == 0 && a + 1 < argc) repeat = atoi(argv[++a]);
        else {
            fprintf(stderr, "usage: %s [--hfov DEG] [--step PX] [--vectors] [--candidates] [--repeat N] FRAME...\n",
                    argv[0]);
            return 2;
        }
    }
    printf("# file window_start yaw_deg familiarity\n");
    for (; a < argc; a++) {
        int width, height, channels, err, i, n;
        ${P}_decision d;
        void *work;
        double *cand = NULL;
        unsigned char *pixels = read_pnm(argv[a], &width, &height, &channels);
        if (pixels == NULL) {
            status = 1;
            continue;
        }
        work = malloc(${P_UP}_WORK_BYTES(width, height)); /* once per frame size on board; per file here */
        n = ${P}_window_count(width, step_px);
        if (candidates && n > 0) cand = (double *)malloc((size_t)n * sizeof(double));
        err = work == NULL ? ${P_UP}_ERR_ARGUMENT
                           : ${P}_window_step(pixels, width, height, channels, hfov_deg, step_px, &d, cand, work);
        if (err) {
            fprintf(stderr, "Error: %s: window step failed (code %d)\n", argv[a], err);
            status = 1;
        } else {
            printf("%s %d %.17g %.17g\n", argv[a], d.window_start, d.yaw_deg, d.familiarity);
            if (repeat > 0) {
                clock_t t0 = clock();
                for (i = 0; i < repeat && !err; i++)
                    err = ${P}_window_step(pixels, width, height, channels, hfov_deg, step_px, &d, NULL, work);
                printf("time %s %.6g ms per step (%d steps, processor time)\n", argv[a],
                       1e3 * (double)(clock() - t0) / CLOCKS_PER_SEC / repeat, repeat);
            }
            if (cand != NULL) {
                printf("candidates %s", argv[a]);
                for (i = 0; i < d.n_windows; i++) printf(" %.17g", cand[i]);
                printf("\n");
            }
            if (vectors) {
                float *v = (float *)malloc(${P_UP}_VECTOR_LEN * sizeof(float)); /* not on the stack: it can be long */
                err = v == NULL ? ${P_UP}_ERR_ARGUMENT : ${P}_encode(pixels, width, height, channels, v, work);
                if (err) {
                    fprintf(stderr, "Error: %s: encode failed (code %d)\n", argv[a], err);
                    status = 1;
                } else {
                    printf("vector %s", argv[a]);
                    for (i = 0; i < ${P_UP}_VECTOR_LEN; i++) printf(" %.9g", v[i]);
                    printf(" familiarity %.17g\n", ${P}_familiarity(v));
                }
                free(v);
            }
        }
        free(cand);
        free(work);
        free(pixels);
    }
    return status;
}
